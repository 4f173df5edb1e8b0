#include "progress.hpp"

#include <unistd.h>
#include <cmath>
#include <cstdio>

#include <fmt/format.h>

namespace gs {

Progress::Progress(bool enabled, double log_interval_s)
    : enabled_(enabled), tty_(isatty(fileno(stderr)) != 0), log_interval_(log_interval_s) {
  start_ = last_print_ = stage_start_ = Clock::now();
}

std::string Progress::format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "--";
  const auto t = static_cast<long long>(s + 0.5);
  if (t >= 3600) return fmt::format("{}h{:02d}m", t / 3600, static_cast<int>((t % 3600) / 60));
  if (t >= 60) return fmt::format("{}m{:02d}s", t / 60, static_cast<int>(t % 60));
  return fmt::format("{}s", t);
}

void Progress::update(const std::string& stage, double fraction, std::int64_t steps,
                      const std::string& detail) {
  if (!enabled_) return;
  const auto now = Clock::now();
  if (stage != stage_) {
    stage_ = stage;
    stage_start_ = now;
    stage_steps0_ = steps;
    stage_fraction0_ = fraction;  // a resumed stage starts part-way
  }
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since < (tty_ ? 0.5 : log_interval_)) return;
  last_print_ = now;
  const double el = std::chrono::duration<double>(now - stage_start_).count();
  const double rate = el > 0 ? static_cast<double>(steps - stage_steps0_) / el : 0.0;
  // The rate of this session: a resumed stage's earlier part took another session's time.
  const double gained = fraction - stage_fraction0_;
  const double eta = gained > 1e-6 ? el * (1.0 - fraction) / gained : NAN;
  const std::string line = fmt::format("[{}] {:5.1f}%  {}  {:.0f} steps/s  ETA {}", stage,
                                       100.0 * fraction, detail, rate, format_duration(eta));
  if (tty_) {
    fmt::print(stderr, "\r\033[K{}", line);
    line_open_ = true;
  } else {
    fmt::print(stderr, "{}\n", line);
  }
  std::fflush(stderr);
}

void Progress::finish(const std::string& message) {
  if (!enabled_) return;
  if (line_open_) fmt::print(stderr, "\r\033[K");
  line_open_ = false;
  const double el = std::chrono::duration<double>(Clock::now() - start_).count();
  fmt::print(stderr, "{} ({})\n", message, format_duration(el));
}

}  // namespace gs
