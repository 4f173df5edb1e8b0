#include "case_schema.hpp"

#include <cmath>
#include <filesystem>
#include <sstream>
#include <type_traits>
#include <utility>

#include <fmt/format.h>

#include "contact_json.hpp"
#include "csv_columns.hpp"
#include "gradation.hpp"

namespace gs {
namespace {

using namespace key_tag;

// --- accessors -------------------------------------------------------------------------------

/// The field at the end of a chain of member pointers (const if `obj` is).
template <auto M, auto... Ms, class T>
auto& field_of(T& obj) {
  if constexpr (sizeof...(Ms) == 0)
    return obj.*M;
  else
    return field_of<Ms...>(obj.*M);
}

struct Access {
  std::function<nlohmann::json(const CaseConfig&)> get;
  std::function<void(CaseConfig&, const nlohmann::json&)> set;
};

/// Get and set of a field of CaseConfig by its chain of member pointers; an enum as its number
/// (a choice names it).
template <auto... Ms>
Access member() {
  return {[](const CaseConfig& c) -> nlohmann::json {
            const auto& v = field_of<Ms...>(c);
            if constexpr (std::is_enum_v<std::remove_cvref_t<decltype(v)>>)
              return static_cast<int>(v);
            else
              return v;
          },
          [](CaseConfig& c, const nlohmann::json& j) {
            auto& v = field_of<Ms...>(c);
            using T = std::remove_cvref_t<decltype(v)>;
            if constexpr (std::is_enum_v<T>)
              v = static_cast<T>(j.get<int>());
            else
              v = j.get<T>();
          }};
}

// --- entries ---------------------------------------------------------------------------------

std::string si_unit(Quantity q) {
  switch (q) {
    case Quantity::stress:
      return "Pa";
    case Quantity::length:
      return "m";
    case Quantity::speed:
      return "m/s";
    case Quantity::density:
      return "kg/m^3";
    case Quantity::stiffness:
      return "N/m per m";  // a force per unit thickness over a length (2D)
  }
  return "";
}

CaseKey simple(std::string path, KeyKind kind, KeyBound bound, unsigned tags, std::string text,
               Access a) {
  CaseKey k;
  k.path = std::move(path);
  k.kind = kind;
  k.bound = bound;
  k.tags = tags;
  k.description = std::move(text);
  k.get = std::move(a.get);
  k.set = std::move(a.set);
  return k;
}

CaseKey quantity(std::string path, Quantity q, KeyBound bound, unsigned tags, std::string text,
                 Access a) {
  CaseKey k =
      simple(std::move(path), KeyKind::quantity, bound, tags, std::move(text), std::move(a));
  k.quantity = q;
  k.unit = si_unit(q);
  return k;
}

/// A choice of an enum field: the strings in the enum's order.
CaseKey choice(std::string path, std::vector<std::string> choices, unsigned tags, std::string text,
               Access a) {
  CaseKey k = simple(std::move(path), KeyKind::choice, KeyBound::none, tags, std::move(text), {});
  k.choices = std::move(choices);
  k.get = [get = a.get, names = k.choices](const CaseConfig& c) {
    return nlohmann::json(names.at(get(c).get<std::size_t>()));
  };
  k.set = [set = a.set, names = k.choices](CaseConfig& c, const nlohmann::json& v) {
    for (std::size_t i = 0; i < names.size(); ++i)
      if (names[i] == v.get<std::string>()) set(c, static_cast<int>(i));
  };
  return k;
}

CaseKey special(std::string path, unsigned tags, std::string unit, std::string text,
                std::function<nlohmann::json(const CaseConfig&)> get,
                std::function<void(JsonNode&, CaseConfig&)> read) {
  CaseKey k = simple(std::move(path), KeyKind::special, KeyBound::none, tags, std::move(text), {});
  k.unit = std::move(unit);
  k.get = std::move(get);
  k.read = std::move(read);
  return k;
}

/// A key written to the case only when `written` holds, with the doc's default.
CaseKey written_when(CaseKey k, std::function<bool(const CaseConfig&)> written,
                     std::string default_text = "") {
  k.written = std::move(written);
  k.default_text = std::move(default_text);
  return k;
}

CaseKey with_default_text(CaseKey k, std::string text) {
  k.default_text = std::move(text);
  return k;
}

// --- the readers of the special keys ---------------------------------------------------------

void accept_description(JsonNode& n, CaseConfig&) {
  n.accept("description");
}

/// {"library": "samples.json", "name": "fine"}: the gradation from a sample library file; the
/// entry is "entry", else the sample's name.
void read_library(JsonNode& s, CaseConfig& c) {
  if (!s.has("library")) return;
  std::filesystem::path lib = s.string("library");
  if (lib.is_relative()) lib = std::filesystem::path(s.file()).parent_path() / lib;
  nlohmann::json doc;
  try {
    doc = load_json_file(lib.string());
  } catch (const InputError& e) {
    s.child("library").fail(e.what());
  }
  JsonNode root(doc, lib.string());
  JsonNode samples = root.child("samples");
  const std::string name = s.string_or("entry", c.sample);
  if (!samples.has(name))
    s.child(s.has("entry") ? "entry" : "name")
        .fail(fmt::format("no sample \"{}\" in {}", name, lib.string()));
  JsonNode entry = samples.child(name);
  JsonNode g = entry.child("gradation_mm");
  c.specimen.gradation = Gradation::from_json(g);
  entry.accept("description");
  entry.accept("paper");
  entry.finish();
}

/// The inline gradation (over the library's); one of the two is needed.
void read_gradation(JsonNode& s, CaseConfig& c) {
  if (s.has("gradation_mm")) {
    JsonNode g = s.child("gradation_mm");
    c.specimen.gradation = Gradation::from_json(g);
  }
  if (c.specimen.gradation.diameter_mm.empty()) s.fail("give gradation_mm or library + name");
}

/// The densest and loosest void ratios of a `dem densities` table (densities_summary.csv, or the
/// folder holding it): its rows "densest" and "loosest", column void_ratio_mean. Throws
/// InputError naming the file.
std::pair<double, double> read_limits_table(std::filesystem::path file) {
  if (std::filesystem::is_directory(file) || file.extension() != ".csv")
    file /= "densities_summary.csv";
  std::vector<std::vector<std::string>> rows;
  std::istringstream text(read_input_file(file.string(), "a table"));
  for (std::string line; std::getline(text, line);)
    if (!line.empty()) rows.push_back(split_csv_line(line));
  auto column = [&](const std::string& name) -> std::size_t {
    if (!rows.empty())
      for (std::size_t k = 0; k < rows[0].size(); ++k)
        if (rows[0][k] == name) return k;
    throw InputError(
        fmt::format("{}: no column {} (expected a `dem densities` table, "
                    "densities_summary.csv)",
                    file.string(), name));
  };
  const std::size_t proc = column("procedure"), e = column("void_ratio_mean");
  double value[2] = {-1.0, -1.0};
  for (std::size_t r = 1; r < rows.size(); ++r)
    for (int k = 0; k < 2; ++k)
      if (rows[r].size() > std::max(proc, e) && rows[r][proc] == (k == 0 ? "densest" : "loosest"))
        value[k] = std::strtod(rows[r][e].c_str(), nullptr);
  if (!(value[0] > 0.0 && value[1] > value[0]))
    throw InputError(
        fmt::format("{}: expected rows densest and loosest with void_ratio_mean "
                    "0 < e_min < e_max",
                    file.string()));
  return {value[0], value[1]};
}

/// sample.void_ratio_limits: [e_min, e_max], or a `dem densities` table (its file or folder,
/// relative to the case's folder) to read them from.
void read_void_ratio_limits(JsonNode& s, CaseConfig& c) {
  if (!s.has("void_ratio_limits")) return;
  JsonNode v = s.child("void_ratio_limits");
  if (v.is_string()) {
    std::filesystem::path f = v.as_string();
    if (f.is_relative()) f = std::filesystem::path(s.file()).parent_path() / f;
    try {
      std::tie(c.target.e_min, c.target.e_max) = read_limits_table(f);
    } catch (const InputError& e) {
      v.fail(e.what());
    }
    return;
  }
  if (!v.is_array() || v.size() != 2)
    v.fail(
        "expected [e_min, e_max] or the path of a `dem densities` table "
        "(densities_summary.csv)");
  c.target.e_min = v.at(0).as_number();
  c.target.e_max = v.at(1).as_number();
  if (!(c.target.e_min > 0.0 && c.target.e_max > c.target.e_min && std::isfinite(c.target.e_max)))
    v.fail(fmt::format("must be 0 < e_min < e_max (got [{}, {}])", c.target.e_min, c.target.e_max));
}

/// shear.protocol: a non-empty array of objects, kept as given (parse_case checks each stage once
/// the whole case is read, docs/protocol.md).
void read_shear_protocol(JsonNode& shear, CaseConfig& c) {
  if (!shear.has("protocol")) return;
  JsonNode list = shear.child("protocol");
  if (!list.is_array() || list.size() == 0)
    list.fail("expected a non-empty array of shear stages (objects of shear keys)");
  c.shear_protocol.clear();
  for (std::size_t k = 0; k < list.size(); ++k) {
    const JsonNode e = list.at(k);
    if (!e.is_object()) e.fail("expected an object of shear keys (a stage, docs/protocol.md)");
    if (e.has("protocol")) e.fail("a stage of shear.protocol has no protocol of its own");
    c.shear_protocol.push_back(e.raw());
  }
}

/// shear.protocol as case_to_json writes it: per stage, its shear keys that case_to_json writes
/// or that differ from the case's own (in SI), so that the file reads back to the same stages.
nlohmann::json shear_protocol_json(const CaseConfig& c) {
  nlohmann::json out = nlohmann::json::array();
  for (std::size_t k = 0; k < c.shear_protocol.size(); ++k) {
    const CaseConfig s = shear_stage_case(c, k);
    nlohmann::json stage = nlohmann::json::object();
    for (const CaseKey& key : case_schema()) {
      if (key.group() != "shear" || key.key() == "protocol" || !key.get) continue;
      const nlohmann::json v = key.get(s);
      if (!key.written || key.written(s) || v != key.get(c)) stage[key.key()] = v;
    }
    out.push_back(std::move(stage));
  }
  return out;
}

/// shear.reload_stresses: the normal stresses of the later stages of a multi-stage test, each a
/// number > 0 [Pa] (docs/multi-stage.md).
void read_reload_stresses(JsonNode& shear, CaseConfig& c) {
  if (!shear.has("reload_stresses")) return;
  JsonNode list = shear.child("reload_stresses");
  if (!list.is_array() || list.size() == 0)
    list.fail("expected a non-empty array of normal stresses [Pa]");
  c.reload_stresses.clear();
  for (std::size_t k = 0; k < list.size(); ++k) {
    const JsonNode v = list.at(k);
    const double s = v.as_number();
    if (!(s > 0.0) || !std::isfinite(s)) v.fail(fmt::format("must be > 0 (got {})", s));
    c.reload_stresses.push_back(s);
  }
}

void read_contact(JsonNode& root, CaseConfig& c) {
  if (!root.has("contact")) return;
  JsonNode ct = root.child("contact");
  c.engine.contact = parse_contact_model(ct, c.engine.contact);
}

/// A number >= 0, or "case": the case's own ball-ball rolling coefficient.
void read_consolidation_rolling(JsonNode& p, CaseConfig& c) {
  if (!p.has("rolling_friction")) return;
  ConsolidationParams& k = c.consolidation;
  JsonNode r = p.child("rolling_friction");
  if (r.is_string()) {
    if (r.as_string() != "case") r.fail("expected a number >= 0 or \"case\"");
    k.rolling_from_case = true;
  } else {
    k.rolling_friction = require_non_negative(p, "rolling_friction", r.as_number());
  }
}

// --- the table -------------------------------------------------------------------------------

/// The contact keys of one family (read by parse_contact_model, which scene files share).
void add_contact_keys(std::vector<CaseKey>& t, const std::string& family,
                      ContactParams ContactModel::*f) {
  using K = KeyBound;
  const auto field = [f](double ContactParams::*p) {
    return Access{[f, p](const CaseConfig& c) { return nlohmann::json(c.engine.contact.*f.*p); },
                  [f, p](CaseConfig& c, const nlohmann::json& v) {
                    c.engine.contact.*f.*p = v.get<double>();
                  }};
  };
  const bool balls = family == "ball_ball";
  const std::string at = "contact/" + family + "/";
  const std::string who = balls ? "ball-ball" : "ball-wall";
  // The preparation replaces the ball-ball friction and both rolling coefficients; the
  // consolidation the ball-ball rolling coefficient (consolidation/rolling_friction).
  const unsigned both = specimen | consolidation | protocol;
  t.push_back(quantity(at + "normal_stiffness", Quantity::stiffness, K::positive, both,
                       who + " normal stiffness k_n [N/m per m]",
                       field(&ContactParams::normal_stiffness)));
  t.push_back(quantity(at + "shear_stiffness", Quantity::stiffness, K::positive, both,
                       who + " shear stiffness k_s [N/m per m]",
                       field(&ContactParams::shear_stiffness)));
  t.push_back(simple(at + "friction", KeyKind::number, K::non_negative,
                     balls ? consolidation | protocol : both, who + " friction coefficient mu [-]",
                     field(&ContactParams::friction)));
  t.push_back(simple(at + "rolling_friction", KeyKind::number, K::non_negative,
                     balls ? protocol : consolidation | protocol,
                     who + " rolling coefficient mu_r [-]",
                     field(&ContactParams::rolling_friction)));
  t.push_back(simple(at + "normal_damping", KeyKind::number, K::non_negative, both,
                     who + " normal dashpot ratio beta_n [-]",
                     field(&ContactParams::normal_damping)));
  t.push_back(simple(at + "shear_damping", KeyKind::number, K::non_negative, both,
                     who + " shear dashpot ratio beta_s [-]",
                     field(&ContactParams::shear_damping)));
  for (auto it = t.end() - 6; it != t.end(); ++it) it->read_elsewhere = true;
}

void add_sample_keys(std::vector<CaseKey>& t) {
  using K = KeyBound;
  t.push_back(
      with_default_text(simple("name", KeyKind::text, K::none, identity,
                               "case id (summary.json, tables) [-]", member<&CaseConfig::name>()),
                        "file name without `.json`"));
  t.push_back(with_default_text(
      special("description", identity, "", "free text [-]", nullptr, accept_description), "none"));
  t.push_back(simple("sample/name", KeyKind::text, K::none, identity | specimen,
                     "the sample's name (case ids, the specimen cache, tables) [-]",
                     member<&CaseConfig::sample>()));
  t.push_back(with_default_text(
      special("sample/library", specimen, "",
              "a sample library file (relative to the case's folder) holding the gradation [-]",
              nullptr, read_library),
      "none"));
  CaseKey entry = special("sample/entry", specimen, "",
                          "with library: the library's entry, when not the sample's name [-]",
                          nullptr, nullptr);
  entry.read_elsewhere = true;
  t.push_back(with_default_text(std::move(entry), "`name`"));
  t.push_back(with_default_text(
      special(
          "sample/gradation_mm", specimen, "mm, %",
          "[diameter, percent passing by mass] points, linear between them [mm, %]",
          [](const CaseConfig& c) { return c.specimen.gradation.to_json(); }, read_gradation),
      "none"));
  t.push_back(simple("sample/porosity", KeyKind::number, K::open_fraction, specimen,
                     "target porosity n of the generated specimen [-]",
                     member<&CaseConfig::specimen, &SpecimenParams::porosity>()));
  t.push_back(simple("sample/seed", KeyKind::integer, K::non_negative_integer, specimen,
                     "seed of the diameters' draw and the placement [-]",
                     member<&CaseConfig::specimen, &SpecimenParams::seed>()));
  // Used by a relative density (preparation.target_relative_density) and reported as the
  // relative density at the start of shear; no trajectory depends on it (a target's frictions
  // enter the stage cache keys themselves).
  t.push_back(written_when(
      special(
          "sample/void_ratio_limits", identity, "",
          "[e_min, e_max] of the gradation, or the path of its `dem densities` table "
          "(densities_summary.csv; relative to the case's folder) [-]",
          [](const CaseConfig& c) {
            return c.target.has_limits() ? nlohmann::json::array({c.target.e_min, c.target.e_max})
                                         : nlohmann::json();
          },
          read_void_ratio_limits),
      [](const CaseConfig& c) { return c.target.has_limits(); }, "none"));
  t.push_back(with_default_text(
      special("sample/description", identity, "", "free text [-]", nullptr, accept_description),
      "none"));
}

void add_box_and_engine_keys(std::vector<CaseKey>& t) {
  using K = KeyBound;
  using Q = Quantity;
  using E = EngineParams;
  using B = ShearBoxGeometry;
  const unsigned both = specimen | protocol;
  t.push_back(quantity("box/length", Q::length, K::positive, specimen,
                       "inner length L of the box at generation [m]",
                       member<&CaseConfig::box, &B::length>()));
  t.push_back(quantity("box/height", Q::length, K::positive, specimen,
                       "specimen height H at generation [m]",
                       member<&CaseConfig::box, &B::height>()));
  t.push_back(simple("box/shear_plane_fraction", KeyKind::number, K::open_fraction, specimen,
                     "height of the shear plane / H [-]",
                     member<&CaseConfig::box, &B::shear_plane_fraction>()));
  t.push_back(quantity("box/extension_length", Q::length, K::positive, specimen,
                       "length of each extension wall, more than the shear displacement [m]",
                       member<&CaseConfig::box, &B::extension_length>()));
  t.push_back(simple("box/upper_wall_extra", KeyKind::number, K::positive, specimen,
                     "the upper side walls reach (1 + extra) H [-]",
                     member<&CaseConfig::box, &B::upper_wall_extra>()));
  t.push_back(quantity("density", Q::density, K::positive, specimen, "grain density rho [kg/m^3]",
                       member<&CaseConfig::engine, &E::density>()));
  t.push_back(
      with_default_text(special("contact", specimen | consolidation | protocol, "",
                                "the contact parameters, ball_ball and ball_wall (contact/...) [-]",
                                nullptr, read_contact),
                        "Table 1"));
  add_contact_keys(t, "ball_ball", &ContactModel::ball_ball);
  add_contact_keys(t, "ball_wall", &ContactModel::ball_wall);
  t.push_back(simple("local_damping", KeyKind::number, K::fraction_from_zero, both,
                     "local damping coefficient alpha of every stage [-]",
                     member<&CaseConfig::engine, &E::local_damping>()));
  t.push_back(simple("mass_scale", KeyKind::number, K::positive, both,
                     "inertial mass multiplier [-]",
                     member<&CaseConfig::engine, &E::mass_scale>()));
  t.push_back(written_when(
      quantity("density_scaling_diameter", Q::length, K::positive, both,
               "smaller disks get the inertial mass of a disk of this diameter (0: none) [m]",
               member<&CaseConfig::engine, &E::density_scaling_diameter>()),
      [](const CaseConfig& c) { return c.engine.density_scaling_diameter > 0.0; }, "none"));
  t.push_back(simple("skin_fraction", KeyKind::number, K::positive, both,
                     "neighbour-list skin / smallest radius [-]",
                     member<&CaseConfig::engine, &E::skin_fraction>()));
  t.push_back(written_when(simple("energy_balance", KeyKind::boolean, K::none, output,
                                  "sum the energy budget's dissipation and work terms [-]",
                                  member<&CaseConfig::engine, &E::energy_balance>()),
                           [](const CaseConfig& c) { return !c.engine.energy_balance; }));
  t.push_back(quantity("normal_stress", Q::stress, K::positive, consolidation | protocol,
                       "normal stress sigma_n of the platen [Pa]",
                       member<&CaseConfig::normal_stress>()));
}

void add_shear_and_preparation_keys(std::vector<CaseKey>& t) {
  using K = KeyBound;
  using Q = Quantity;
  using S = SpecimenParams;
  t.push_back(quantity("shear/speed", Q::speed, K::positive, protocol,
                       "speed of the upper box, +x [m/s]", member<&CaseConfig::shear_speed>()));
  t.push_back(quantity("shear/displacement", Q::length, K::positive, protocol,
                       "shear displacement at the end of the test [m]",
                       member<&CaseConfig::shear_displacement>()));
  t.push_back(written_when(
      simple("shear/local_damping", KeyKind::number, K::fraction_from_zero, protocol,
             "the shear stage's local damping coefficient (default: local_damping) [-]",
             {[](const CaseConfig& c) { return nlohmann::json(shear_local_damping(c)); },
              [](CaseConfig& c, const nlohmann::json& v) {
                c.shear_local_damping = v.get<double>();
              }}),
      [](const CaseConfig& c) { return c.shear_local_damping >= 0.0; },
      "the case's `local_damping`"));
  t.push_back(written_when(
      choice("shear/damping_reference", {"absolute", "mean_flow"}, protocol,
             "what the shear's local damping acts on: the velocities, or those relative to the "
             "mean flow [-]",
             member<&CaseConfig::shear_damping_reference>()),
      [](const CaseConfig& c) {
        return c.shear_damping_reference == DampingReference::mean_flow;
      }));
  t.push_back(written_when(
      choice("shear/platen", {"servo", "fixed"}, protocol,
             "the platen during the shear: servo-held at normal_stress (drained), or held at its "
             "height (constant volume) [-]",
             member<&CaseConfig::shear_platen>()),
      [](const CaseConfig& c) { return c.shear_platen == PlatenControl::fixed; }));
  const auto critical = [](const CaseConfig& c) { return c.shear_end == ShearEnd::critical_state; };
  t.push_back(written_when(choice("shear/until", {"displacement", "critical_state"}, protocol,
                                  "what ends the shear: shear/displacement, or the steady state "
                                  "(docs/critical-state.md) with shear/displacement as the cap [-]",
                                  member<&CaseConfig::shear_end>()),
                           critical));
  t.push_back(written_when(quantity("shear/steady_window", Q::length, K::positive, protocol,
                                    "shear displacement the steady-state lines are fitted over [m]",
                                    member<&CaseConfig::steady, &SteadyStateParams::window>()),
                           critical));
  t.push_back(
      written_when(simple("shear/steady_ratio_change", KeyKind::number, K::positive, protocol,
                          "largest change of tau / sigma_n over the window, from its line [-]",
                          member<&CaseConfig::steady, &SteadyStateParams::ratio_change>()),
                   critical));
  t.push_back(written_when(
      simple("shear/steady_volume_change", KeyKind::number, K::positive, protocol,
             "largest dilation rate d(dy)/du (constant volume: change of sigma_n / sigma_n0 over "
             "the window) [-]",
             member<&CaseConfig::steady, &SteadyStateParams::volume_change>()),
      critical));
  const auto cyclic = [](const CaseConfig& c) { return c.cyclic.any(); };
  t.push_back(written_when(
      quantity("shear/cyclic_amplitude", Q::length, K::non_negative, protocol,
               "a cyclic shear: the upper box to +amplitude, through the start to -amplitude and "
               "back, `cycles` times (0: a monotonic shear; docs/cyclic.md) [m]",
               member<&CaseConfig::cyclic, &CyclicParams::amplitude>()),
      cyclic));
  t.push_back(written_when(
      quantity("shear/cyclic_stress_amplitude", Q::stress, K::non_negative, protocol,
               "a stress-controlled cyclic shear: the box turns where tau reaches +-this, "
               "shear/displacement caps |u| (0: none; docs/cyclic.md) [Pa]",
               member<&CaseConfig::cyclic, &CyclicParams::stress_amplitude>()),
      [](const CaseConfig& c) { return c.cyclic.stress_amplitude > 0.0; }));
  t.push_back(written_when(simple("shear/cycles", KeyKind::integer, K::positive_integer, protocol,
                                  "the number of cycles of a cyclic shear [-]",
                                  member<&CaseConfig::cyclic, &CyclicParams::cycles>()),
                           cyclic));
  CaseKey reload = special(
      "shear/reload_stresses", protocol, "Pa",
      "multi-stage loading: the normal stresses of the stages after the first, each sheared by "
      "shear/displacement after the platen holds it (docs/multi-stage.md) [Pa]",
      [](const CaseConfig& c) { return nlohmann::json(c.reload_stresses); }, read_reload_stresses);
  t.push_back(written_when(
      std::move(reload), [](const CaseConfig& c) { return !c.reload_stresses.empty(); }, "none"));
  t.push_back(written_when(
      quantity("shear/stage_end_after_peak", Q::length, K::non_negative, protocol,
               "multi-stage loading: a stage ends once its peak lies this far behind, at most at "
               "shear/displacement (0: at shear/displacement; docs/multi-stage.md) [m]",
               member<&CaseConfig::stage_end_after_peak>()),
      [](const CaseConfig& c) { return c.stage_end_after_peak > 0.0; }));
  t.push_back(written_when(
      simple("shear/reconsolidate", KeyKind::boolean, K::none, protocol,
             "before the box moves, it rests while the platen's servo brings sigma_n to "
             "normal_stress by the consolidation's criterion (docs/protocol.md) [-]",
             member<&CaseConfig::shear_reconsolidate>()),
      [](const CaseConfig& c) { return c.shear_reconsolidate; }));
  t.push_back(written_when(
      special("shear/protocol", protocol, "",
              "the shear stages after the confinement, in order: each an object of shear keys "
              "over this object's own (docs/protocol.md) [-]",
              shear_protocol_json, read_shear_protocol),
      [](const CaseConfig& c) { return !c.shear_protocol.empty(); }, "one stage: this object"));
  // With a target after confinement the search sets it (not written, and refused if given).
  t.push_back(written_when(
      simple("preparation/friction", KeyKind::number, K::non_negative, specimen,
             "ball-ball friction while the specimen is made [-]",
             member<&CaseConfig::specimen, &S::preparation_friction>()),
      [](const CaseConfig& c) { return !c.target.any(); }, "0.1; with a target: the search's"));
  // The target after confinement decides preparation.friction and consolidation.friction by a
  // search (docs/densities.md); those enter the stage cache keys, so these keys do not.
  const auto target = [](const CaseConfig& c) { return c.target.any(); };
  t.push_back(written_when(
      simple("preparation/target_porosity", KeyKind::number, K::open_fraction, identity,
             "the porosity after confinement the preparation's friction is searched for "
             "(docs/densities.md) [-]",
             member<&CaseConfig::target, &DensityTarget::porosity>()),
      [](const CaseConfig& c) { return c.target.porosity >= 0.0; }, "none"));
  t.push_back(written_when(
      simple("preparation/target_relative_density", KeyKind::number, K::non_negative, identity,
             "the relative density after confinement (0 to 1, needs sample.void_ratio_limits; "
             "docs/densities.md) [-]",
             member<&CaseConfig::target, &DensityTarget::relative_density>()),
      [](const CaseConfig& c) { return c.target.relative_density >= 0.0; }, "none"));
  t.push_back(
      written_when(simple("preparation/target_tolerance", KeyKind::number, K::positive, identity,
                          "with a target: the largest miss of the porosity after confinement [-]",
                          member<&CaseConfig::target, &DensityTarget::tolerance>()),
                   target));
  t.push_back(written_when(
      simple("preparation/target_max_confinements", KeyKind::integer, K::positive_integer, identity,
             "with a target: the search's most confinements per seed [-]",
             member<&CaseConfig::target, &DensityTarget::max_confinements>()),
      target));
  t.push_back(simple("preparation/placement_radius_factor", KeyKind::number, K::open_fraction,
                     specimen, "radii at placement / final radii s0 [-]",
                     member<&CaseConfig::specimen, &S::placement_radius_factor>()));
  t.push_back(simple("preparation/expansion_increments", KeyKind::integer, K::positive_integer,
                     specimen, "radius increments K [-]",
                     member<&CaseConfig::specimen, &S::expansion_increments>()));
  t.push_back(simple("preparation/steps_per_increment", KeyKind::integer, K::positive_integer,
                     specimen, "cycles after each radius increment [steps]",
                     member<&CaseConfig::specimen, &S::steps_per_increment>()));
  t.push_back(simple("preparation/equilibrium_ratio", KeyKind::number, K::positive, specimen,
                     "unbalanced-force ratio that ends the stage [-]",
                     member<&CaseConfig::specimen, &S::equilibrium_ratio>()));
  t.push_back(simple("preparation/max_equilibrium_steps", KeyKind::integer, K::non_negative_integer,
                     specimen, "the most cycles of equilibration [steps]",
                     member<&CaseConfig::specimen, &S::max_equilibrium_steps>()));
}

void add_consolidation_and_servo_keys(std::vector<CaseKey>& t) {
  using K = KeyBound;
  using C = ConsolidationParams;
  t.push_back(choice("consolidation/lateral", {"servo", "fixed"}, consolidation,
                     "the side walls: servo-controlled to lateral_stress, or fixed [-]",
                     member<&CaseConfig::consolidation, &C::lateral>()));
  t.push_back(with_default_text(
      quantity("consolidation/lateral_stress", Quantity::stress, K::positive, consolidation,
               "sigma_h of the side walls (default: normal_stress) [Pa]",
               {[](const CaseConfig& c) { return nlohmann::json(lateral_stress_target(c)); },
                [](CaseConfig& c, const nlohmann::json& v) {
                  c.consolidation.lateral_stress = v.get<double>();
                }}),
      "`normal_stress`"));
  CaseKey rolling = special(
      "consolidation/rolling_friction", consolidation, "",
      "the ball-ball rolling coefficient while consolidating, or \"case\" for the case's [-]",
      [](const CaseConfig& c) {
        return c.consolidation.rolling_from_case ? nlohmann::json("case")
                                                 : nlohmann::json(c.consolidation.rolling_friction);
      },
      read_consolidation_rolling);
  rolling.bound = K::non_negative;  // its reader's check
  t.push_back(std::move(rolling));
  t.push_back(written_when(
      simple("consolidation/friction", KeyKind::number, K::non_negative, consolidation,
             "the ball-ball friction while consolidating (default: the case's; docs/densities.md) "
             "[-]",
             {[](const CaseConfig& c) { return nlohmann::json(consolidation_friction(c)); },
              [](CaseConfig& c, const nlohmann::json& v) {
                c.consolidation.friction = v.get<double>();
              }}),
      [](const CaseConfig& c) { return c.consolidation.friction >= 0.0; },
      "the case's `contact.ball_ball.friction`"));
  t.push_back(simple("consolidation/stress_tolerance", KeyKind::number, K::positive, consolidation,
                     "abs(sigma / sigma_target - 1) that ends the stage [-]",
                     member<&CaseConfig::consolidation, &C::stress_tolerance>()));
  t.push_back(simple("consolidation/equilibrium_ratio", KeyKind::number, K::positive, consolidation,
                     "unbalanced-force ratio that ends the stage [-]",
                     member<&CaseConfig::consolidation, &C::equilibrium_ratio>()));
  t.push_back(simple("consolidation/check_interval", KeyKind::integer, K::positive_integer,
                     consolidation, "steps between checks [steps]",
                     member<&CaseConfig::consolidation, &C::check_interval>()));
  t.push_back(simple("consolidation/min_steps", KeyKind::integer, K::non_negative_integer,
                     consolidation, "never shorter [steps]",
                     member<&CaseConfig::consolidation, &C::min_steps>()));
  t.push_back(simple("consolidation/max_steps", KeyKind::integer, K::positive_integer,
                     consolidation, "gives up after this many steps, >= min_steps [steps]",
                     member<&CaseConfig::consolidation, &C::max_steps>()));
  t.push_back(simple("consolidation/consecutive_checks", KeyKind::integer, K::positive_integer,
                     consolidation, "checks in a row that must pass [-]",
                     member<&CaseConfig::consolidation, &C::consecutive_checks>()));
  t.push_back(simple("servo/gain", KeyKind::number, K::fraction_to_one, consolidation | protocol,
                     "alpha_s of the platen [-]", member<&CaseConfig::servo_gain>()));
  t.push_back(quantity("servo/max_speed", Quantity::speed, K::positive, consolidation | protocol,
                       "cap on the platen's speed [m/s]", member<&CaseConfig::servo_max_speed>()));
  t.push_back(simple("servo/lateral_gain", KeyKind::number, K::fraction_to_one, consolidation,
                     "alpha_s of the side walls (servo confinement) [-]",
                     member<&CaseConfig::lateral_gain>()));
  t.push_back(quantity("servo/lateral_max_speed", Quantity::speed, K::positive, consolidation,
                       "cap on the side walls' speed [m/s]",
                       member<&CaseConfig::lateral_max_speed>()));
}

void add_timestep_and_output_keys(std::vector<CaseKey>& t) {
  using K = KeyBound;
  using Q = Quantity;
  using O = OutputParams;
  t.push_back(simple("timestep/safety", KeyKind::number, K::fraction_to_one, specimen | protocol,
                     "dt = safety x the critical step [-]",
                     member<&CaseConfig::timestep_safety>()));
  t.push_back(quantity("max_particle_speed", Q::speed, K::positive, protocol,
                       "a faster disk stops the run as unphysical (not in the identity) [m/s]",
                       member<&CaseConfig::max_particle_speed>()));
  t.push_back(quantity("output/interval", Q::length, K::positive, output,
                       "shear displacement between time-series rows [m]",
                       member<&CaseConfig::output, &O::interval>()));
  t.push_back(quantity("output/snapshot_interval", Q::length, K::non_negative, output,
                       "shear displacement between the series' snapshots (0: none) [m]",
                       member<&CaseConfig::output, &O::snapshot_interval>()));
  t.push_back(simple("output/circle_rows", KeyKind::integer, K::positive_integer, output,
                     "rows of the measurement circles [-]",
                     member<&CaseConfig::output, &O::circle_rows>()));
  t.push_back(simple("output/circle_cols", KeyKind::integer, K::positive_integer, output,
                     "columns of the measurement circles [-]",
                     member<&CaseConfig::output, &O::circle_cols>()));
  t.push_back(simple("output/map_nx", KeyKind::integer, K::positive_integer, output,
                     "cells of the porosity map along x [-]",
                     member<&CaseConfig::output, &O::map_nx>()));
  t.push_back(simple("output/map_ny", KeyKind::integer, K::positive_integer, output,
                     "cells of the porosity map along y [-]",
                     member<&CaseConfig::output, &O::map_ny>()));
  t.push_back(simple("output/profile_bins", KeyKind::integer, K::positive_integer, output,
                     "strips of the porosity profile [-]",
                     member<&CaseConfig::output, &O::profile_bins>()));
  t.push_back(quantity("output/shear_band_half_width", Q::length, K::positive, output,
                       "half width w of the band y_c +- w around the shear plane [m]",
                       member<&CaseConfig::output, &O::shear_band_half_width>()));
}

/// The bound's check of a value that was given.
void check_bound(const CaseKey& k, JsonNode& n, const nlohmann::json& v) {
  const std::string key = k.key();
  switch (k.bound) {
    case KeyBound::none:
      return;
    case KeyBound::positive:
      require_positive(n, key, v.get<double>());
      return;
    case KeyBound::non_negative:
      require_non_negative(n, key, v.get<double>());
      return;
    case KeyBound::open_fraction:
      if (const double x = v.get<double>(); !(x > 0.0 && x < 1.0))
        n.child(key).fail("must be in (0, 1)");
      return;
    case KeyBound::fraction_from_zero:
      if (const double x = v.get<double>(); !(x >= 0.0 && x < 1.0))
        n.child(key).fail("must be in [0, 1)");
      return;
    case KeyBound::fraction_to_one:
      if (const double x = v.get<double>(); !(x > 0.0 && x <= 1.0))
        n.child(key).fail("must be in (0, 1]");
      return;
    case KeyBound::positive_integer:
      if (v.get<std::int64_t>() < 1) n.child(key).fail("must be a positive integer");
      return;
    case KeyBound::non_negative_integer:
      if (v.get<std::int64_t>() < 0) n.child(key).fail("must be >= 0");
      return;
  }
}

}  // namespace

std::string CaseKey::group() const {
  const auto slash = path.rfind('/');
  return slash == std::string::npos ? "" : path.substr(0, slash);
}

std::string CaseKey::key() const {
  const auto slash = path.rfind('/');
  return slash == std::string::npos ? path : path.substr(slash + 1);
}

std::string CaseKey::column_unit() const {
  if (kind != KeyKind::number && kind != KeyKind::integer && kind != KeyKind::quantity) return "";
  // "m/s" -> "m_per_s", "kg/m^3" -> "kg_per_m3", "N/m per m" -> "N_per_m_per_m".
  std::string out;
  for (std::size_t i = 0; i < unit.size(); ++i) {
    if (unit[i] == '/') {
      out += "_per_";
    } else if (unit.compare(i, 5, " per ") == 0) {
      out += "_per_";
      i += 4;
    } else if (unit[i] != '^') {
      out += unit[i];
    }
  }
  return out;
}

nlohmann::json CaseKey::default_value() const {
  return get ? get(CaseConfig{}) : nlohmann::json(nullptr);
}

const std::vector<CaseKey>& case_schema() {
  static const std::vector<CaseKey> table = [] {
    std::vector<CaseKey> t;
    add_sample_keys(t);
    add_box_and_engine_keys(t);
    add_shear_and_preparation_keys(t);
    add_consolidation_and_servo_keys(t);
    add_timestep_and_output_keys(t);
    return t;
  }();
  return table;
}

const CaseKey* find_case_key(std::string_view path) {
  std::string p(path);
  for (char& ch : p)
    if (ch == '.') ch = '/';
  for (const CaseKey& k : case_schema())
    if (k.path == p) return &k;
  return nullptr;
}

void read_case_key(const CaseKey& k, JsonNode& n, CaseConfig& c) {
  if (k.kind == KeyKind::special) {
    k.read(n, c);
    return;
  }
  const std::string key = k.key();
  if (!n.has(key)) return;  // the default stays
  nlohmann::json v;
  switch (k.kind) {
    case KeyKind::number:
      v = n.number(key);
      break;
    case KeyKind::quantity:
      v = n.quantity(key, k.quantity);
      break;
    case KeyKind::integer:
      v = n.child(key).as_int();
      break;
    case KeyKind::boolean:
      v = n.child(key).as_bool();
      break;
    case KeyKind::text:
      v = n.string(key);
      break;
    case KeyKind::choice:
      v = n.choice(key, k.choices, "");
      break;
    case KeyKind::special:
      return;
  }
  check_bound(k, n, v);
  k.set(c, v);
}

nlohmann::json case_keys_json(const CaseConfig& c, unsigned tags, bool all_keys) {
  nlohmann::json j = nlohmann::json::object();
  for (const CaseKey& k : case_schema()) {
    if (!k.get || !(k.tags & tags)) continue;
    if (!all_keys && k.written && !k.written(c)) continue;
    j[nlohmann::json::json_pointer("/" + k.path)] = k.get(c);
  }
  return j;
}

}  // namespace gs
