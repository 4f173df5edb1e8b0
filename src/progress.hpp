#pragma once
// Progress reporting for long runs: on a terminal, one line redrawn in place (stage, fraction,
// steps/s, ETA); otherwise a plain log line every `log_interval` seconds, so batch logs stay
// readable. Output goes to stderr, keeping stdout for results.
#include <chrono>
#include <string>

namespace gs {

class Progress {
 public:
  explicit Progress(bool enabled = true, double log_interval_s = 30.0);
  /// fraction in [0, 1] of the current stage; `detail` is free text (e.g. "shear 0.52 mm").
  void update(const std::string& stage, double fraction, std::int64_t steps,
              const std::string& detail = "");
  /// Ends the in-place line (if any) and prints a final message.
  void finish(const std::string& message);
  static std::string format_duration(double seconds);

 private:
  using Clock = std::chrono::steady_clock;
  bool enabled_;
  bool tty_;
  double log_interval_;
  Clock::time_point start_, last_print_, stage_start_;
  std::string stage_;
  std::int64_t stage_steps0_ = 0;
  double stage_fraction0_ = 0;  ///< the stage's fraction when this session first saw it
  bool line_open_ = false;
};

}  // namespace gs
