#include "json_input.hpp"

#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <sstream>

#include <fmt/format.h>

namespace gs {

std::string read_input_file(const std::string& path, const char* what) {
  // A regular file of reasonable size (not a device or a pipe that never ends: bounds before
  // work); the parsed document takes several times the text's size in memory.
  constexpr std::uintmax_t kMaxBytes = 64u << 20;
  std::error_code ec;
  if (std::filesystem::exists(path, ec) && !std::filesystem::is_regular_file(path, ec))
    throw InputError(fmt::format("{}: not a regular file", path));
  if (const std::uintmax_t n = std::filesystem::file_size(path, ec); !ec && n > kMaxBytes)
    throw InputError(fmt::format("{}: {} bytes, more than the limit of {} bytes of {}", path, n,
                                 kMaxBytes, what));
  std::ifstream in(path);
  if (!in)
    throw InputError(fmt::format("{}: cannot open file ({}; looked for {})", path,
                                 std::strerror(errno),
                                 std::filesystem::absolute(path).lexically_normal().string()));
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

nlohmann::json load_json_file(const std::string& path) {
  const std::string text =
      read_input_file(path, "a JSON input (give many particles in a CSV file)");
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {  // parse errors and out-of-range numbers
    throw InputError(fmt::format("{}: malformed JSON: {}", path, e.what()));
  }
}

JsonNode::JsonNode(const nlohmann::json& j, std::string file, std::string path)
    : j_(j), file_(std::move(file)), path_(std::move(path)) {}

void JsonNode::fail(const std::string& msg) const {
  throw InputError(fmt::format("{}: {}: {}", file_, path_.empty() ? "/" : path_, msg));
}

bool JsonNode::has(const std::string& key) const {
  return j_.is_object() && j_.contains(key);
}

JsonNode JsonNode::child(const std::string& key) {
  if (!j_.is_object()) fail("expected an object");
  if (!j_.contains(key)) fail(fmt::format("missing key \"{}\"", key));
  used_.insert(key);
  return JsonNode(j_.at(key), file_, path_ + "/" + key);
}

JsonNode JsonNode::at(std::size_t index) const {
  if (!j_.is_array()) fail("expected an array");
  if (index >= j_.size()) fail(fmt::format("index {} out of range", index));
  return JsonNode(j_.at(index), file_, path_ + "/" + std::to_string(index));
}

std::size_t JsonNode::size() const {
  if (!j_.is_array() && !j_.is_object()) fail("expected an array or object");
  return j_.size();
}

std::vector<std::string> JsonNode::keys() const {
  if (!j_.is_object()) fail("expected an object");
  std::vector<std::string> out;
  for (auto it = j_.begin(); it != j_.end(); ++it) out.push_back(it.key());
  return out;
}

double JsonNode::as_number() const {
  if (!j_.is_number()) fail("expected a number");
  return j_.get<double>();
}

std::int64_t JsonNode::as_int() const {
  if (j_.is_number_integer()) return j_.get<std::int64_t>();
  if (j_.is_number_float()) {
    const double v = j_.get<double>();
    if (v == static_cast<double>(static_cast<std::int64_t>(v))) return static_cast<std::int64_t>(v);
  }
  fail("expected an integer");
}

bool JsonNode::as_bool() const {
  if (!j_.is_boolean()) fail("expected true or false");
  return j_.get<bool>();
}

std::string JsonNode::as_string() const {
  if (!j_.is_string()) fail("expected a string");
  return j_.get<std::string>();
}

Vec2 JsonNode::as_vec2() const {
  if (!j_.is_array() || j_.size() != 2 || !j_[0].is_number() || !j_[1].is_number())
    fail("expected an array of two numbers [x, y]");
  return {j_[0].get<double>(), j_[1].get<double>()};
}

double JsonNode::number(const std::string& key) {
  return child(key).as_number();
}
double JsonNode::number_or(const std::string& key, double def) {
  return has(key) ? child(key).as_number() : def;
}
namespace {

struct UnitOf {
  const char* name;
  int exponent;  ///< SI value = number x 10^exponent
};

const std::vector<UnitOf>& units_of(Quantity q) {
  static const std::vector<UnitOf> stress = {{"Pa", 0}, {"kPa", 3}, {"MPa", 6}, {"GPa", 9}};
  static const std::vector<UnitOf> length = {{"m", 0}, {"cm", -2}, {"mm", -3}, {"um", -6}};
  static const std::vector<UnitOf> speed = {{"m/s", 0}, {"cm/s", -2}, {"mm/s", -3}};
  static const std::vector<UnitOf> density = {
      {"kg/m3", 0}, {"kg/m^3", 0}, {"g/cm3", 3}, {"g/cm^3", 3}};
  static const std::vector<UnitOf> stiffness = {{"N/m", 0}, {"kN/m", 3}, {"MN/m", 6}, {"GN/m", 9}};
  switch (q) {
    case Quantity::stress:
      return stress;
    case Quantity::length:
      return length;
    case Quantity::speed:
      return speed;
    case Quantity::density:
      return density;
    case Quantity::stiffness:
      return stiffness;
  }
  return stress;
}

/// "<number> <unit>" in SI, or NaN with `why` set.
double parse_quantity(const std::string& text, Quantity q, std::string& why) {
  const std::vector<UnitOf>& units = units_of(q);
  std::string accepted;
  for (const auto& u : units) accepted += (accepted.empty() ? "" : ", ") + std::string(u.name);
  const std::size_t b = text.find_first_not_of(" \t");
  const std::size_t e = text.find_last_not_of(" \t");
  const std::string t = b == std::string::npos ? "" : text.substr(b, e - b + 1);
  // The number: digits, a point, an exponent; then the unit after optional spaces.
  std::size_t k = 0;
  if (k < t.size() && (t[k] == '+' || t[k] == '-')) ++k;
  const std::size_t m0 = 0;
  while (k < t.size() && (std::isdigit(static_cast<unsigned char>(t[k])) || t[k] == '.')) ++k;
  const std::string mantissa = t.substr(m0, k);
  long exponent = 0;
  if (k < t.size() && (t[k] == 'e' || t[k] == 'E') && k + 1 < t.size() &&
      (std::isdigit(static_cast<unsigned char>(t[k + 1])) || t[k + 1] == '-' || t[k + 1] == '+')) {
    std::size_t j = k + 1;
    if (t[j] == '-' || t[j] == '+') ++j;
    const std::size_t d0 = j;
    while (j < t.size() && std::isdigit(static_cast<unsigned char>(t[j]))) ++j;
    if (j > d0) {
      exponent = std::strtol(t.substr(k + 1, j - k - 1).c_str(), nullptr, 10);
      k = j;
    }
  }
  while (k < t.size() && t[k] == ' ') ++k;
  const std::string unit = t.substr(k);
  const bool digits = mantissa.find_first_of("0123456789") != std::string::npos;
  if (!digits || unit.empty()) {
    why = fmt::format(
        "expected a number (SI) or a value with its unit, e.g. \"150 kPa\" (units: {})", accepted);
    return std::numeric_limits<double>::quiet_NaN();
  }
  for (const auto& u : units)
    if (unit == u.name) {
      const std::string si = fmt::format("{}e{}", mantissa, exponent + u.exponent);
      char* end = nullptr;
      const double v = std::strtod(si.c_str(), &end);
      if (end != si.c_str() + si.size() || !std::isfinite(v)) break;
      return v;
    }
  why = fmt::format("\"{}\": the unit \"{}\" is not one of {}", text, unit, accepted);
  return std::numeric_limits<double>::quiet_NaN();
}

}  // namespace

double JsonNode::quantity(const std::string& key, Quantity q) {
  JsonNode c = child(key);
  if (c.raw().is_number()) return c.as_number();
  if (!c.raw().is_string()) c.fail("expected a number (SI) or a string with its unit");
  std::string why;
  const double v = parse_quantity(c.raw().get<std::string>(), q, why);
  if (!why.empty()) c.fail(why);
  return v;
}
double JsonNode::quantity_or(const std::string& key, double def, Quantity q) {
  return has(key) ? quantity(key, q) : def;
}

std::int64_t JsonNode::integer_or(const std::string& key, std::int64_t def) {
  return has(key) ? child(key).as_int() : def;
}
bool JsonNode::boolean_or(const std::string& key, bool def) {
  return has(key) ? child(key).as_bool() : def;
}
std::string JsonNode::string(const std::string& key) {
  return child(key).as_string();
}
std::string JsonNode::string_or(const std::string& key, const std::string& def) {
  return has(key) ? child(key).as_string() : def;
}
Vec2 JsonNode::vec2_or(const std::string& key, Vec2 def) {
  return has(key) ? child(key).as_vec2() : def;
}

std::string JsonNode::choice(const std::string& key, const std::vector<std::string>& allowed,
                             const std::string& def) {
  if (!has(key)) return def;
  JsonNode c = child(key);
  const std::string v = c.as_string();
  for (const auto& a : allowed)
    if (a == v) return v;
  c.fail(fmt::format("\"{}\" is not one of: {}", v, fmt::join(allowed, ", ")));
}

void JsonNode::finish() const {
  if (!j_.is_object()) return;
  for (auto it = j_.begin(); it != j_.end(); ++it) {
    if (!used_.count(it.key()))
      throw InputError(fmt::format("{}: {}/{}: unknown key", file_, path_, it.key()));
  }
}

double require_positive(const JsonNode& n, const std::string& key, double v) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw InputError(fmt::format("{}: {}/{}: must be > 0 (got {})", n.file(), n.path(), key, v));
  return v;
}

double require_non_negative(const JsonNode& n, const std::string& key, double v) {
  if (!(v >= 0.0) || !std::isfinite(v))
    throw InputError(fmt::format("{}: {}/{}: must be >= 0 (got {})", n.file(), n.path(), key, v));
  return v;
}

}  // namespace gs
