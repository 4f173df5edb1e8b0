#pragma once
// Strict JSON input: every value is read through a JsonNode that knows its file and JSON path, so
// errors name both ("scene.json: /particles/3/radius: must be > 0"); every key that is present but
// never read is an error (unknown keys are not silently ignored). Enums are validated by hand.
#include <memory>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "vec2.hpp"

namespace gs {

/// An input error: the program maps it to exit code 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The text of an input file: a regular file of at most 64 MiB (`what` names the input in the
/// message of a larger one), else an InputError naming the file.
std::string read_input_file(const std::string& path, const char* what);
/// Reads and parses a JSON file; malformed JSON is an InputError naming the file and position.
nlohmann::json load_json_file(const std::string& path);

/// What a dimensional value measures: a key of that kind takes a number in SI units or a string
/// with its unit ("150 kPa", "0.5 mm"); see JsonNode::quantity_or.
enum class Quantity { stress, length, speed, density, stiffness };

class JsonNode {
 public:
  JsonNode(const nlohmann::json& j, std::string file, std::string path = "");
  ~JsonNode() = default;
  JsonNode(const JsonNode&) = delete;
  JsonNode& operator=(const JsonNode&) = delete;
  JsonNode(JsonNode&&) = default;

  const std::string& path() const { return path_; }
  const std::string& file() const { return file_; }
  const nlohmann::json& raw() const { return j_; }
  [[noreturn]] void fail(const std::string& msg) const;

  bool is_object() const { return j_.is_object(); }
  bool is_array() const { return j_.is_array(); }
  bool is_string() const { return j_.is_string(); }
  bool has(const std::string& key) const;

  /// Child by key (must exist) / by index.
  JsonNode child(const std::string& key);
  JsonNode at(std::size_t index) const;
  std::size_t size() const;
  std::vector<std::string> keys() const;

  // Typed reads of this node.
  double as_number() const;
  std::int64_t as_int() const;
  bool as_bool() const;
  std::string as_string() const;
  Vec2 as_vec2() const;

  // Typed reads of a child key; the `_or` forms supply the default when the key is absent.
  double number(const std::string& key);
  double number_or(const std::string& key, double def);
  std::int64_t integer_or(const std::string& key, std::int64_t def);
  bool boolean_or(const std::string& key, bool def);
  std::string string(const std::string& key);
  std::string string_or(const std::string& key, const std::string& def);
  Vec2 vec2_or(const std::string& key, Vec2 def);
  std::string choice(const std::string& key, const std::vector<std::string>& allowed,
                     const std::string& def);
  /// A dimensional value [SI]: a number (SI), or a string "<number> <unit>" with a unit of its
  /// quantity (stress: Pa, kPa, MPa, GPa; length: m, cm, mm, um; speed: m/s, cm/s, mm/s; density:
  /// kg/m3, g/cm3; stiffness: N/m, kN/m, MN/m, GN/m), converted by a power of ten with one
  /// rounding (the value of the same decimal written in SI: "0.5 mm" is 0.0005 exactly as that
  /// literal). Another unit or text is an error naming the path and the units it takes.
  double quantity(const std::string& key, Quantity q);
  double quantity_or(const std::string& key, double def, Quantity q);

  /// Marks a key as known without reading it (e.g. comments).
  void accept(const std::string& key) { used_.insert(key); }
  /// Throws for every key of this object that was not read.
  void finish() const;

 private:
  const nlohmann::json& j_;
  std::string file_, path_;
  std::set<std::string> used_;
};

// Range checks that name the path.
double require_positive(const JsonNode& n, const std::string& key, double v);
double require_non_negative(const JsonNode& n, const std::string& key, double v);

}  // namespace gs
