// A case file read and written by the schema (case_schema.cpp): parse_case, case_to_json and
// the case's identity. Beside case_config.cpp, which holds the case itself, so that the schema
// (which knows the case) sits between the two.
#include "case_config.hpp"

#include <algorithm>
#include <filesystem>
#include <functional>
#include <optional>

#include <fmt/format.h>

#include "case_schema.hpp"
#include "json_input.hpp"

namespace gs {
namespace {

/// Opens the object of a case's keys: "sample" must be there, as an object; the others may be
/// left out (their keys keep their defaults).
void open_group(JsonNode& root, const std::string& group, std::optional<JsonNode>& node) {
  if (group == "sample") {
    node.emplace(root.child("sample"));
    if (!node->is_object())
      node->fail("expected an object with name, gradation_mm, porosity, seed");
  } else if (root.has(group)) {
    node.emplace(root.child(group));
  }
}

/// The checks across the keys of a shear stage (`key(name)`: the node of its key, `where`: of
/// the stage as a whole): the case's shear object, and each stage of shear.protocol.
void check_shear_keys(const CaseConfig& c, const std::function<JsonNode(const char*)>& key,
                      JsonNode& where) {
  if (c.cyclic.amplitude > 0.0 && c.cyclic.stress_amplitude > 0.0)
    key("cyclic_stress_amplitude")
        .fail(
            "a cyclic shear is displacement- or stress-controlled: give cyclic_amplitude or "
            "cyclic_stress_amplitude, not both");
  if (c.cyclic.any() && !c.reload_stresses.empty())
    key("reload_stresses")
        .fail("multi-stage loading is a monotonic shear: not with shear.cyclic_amplitude");
  if (c.cyclic.any()) {
    // A cyclic shear (docs/cyclic.md): the amplitude (stress-controlled: the displacement, its
    // cap) reaches out.
    if (c.cyclic.stress_amplitude > 0.0 && c.shear_displacement >= c.box.extension_length)
      where.fail(
          fmt::format("shear displacement {} m (the cap on |u| of a stress-controlled cyclic "
                      "shear) needs box.extension_length > it (is {} m)",
                      c.shear_displacement, c.box.extension_length));
    if (c.cyclic.amplitude >= c.box.extension_length)
      where.fail(
          fmt::format("shear cyclic_amplitude {} m needs box.extension_length > it (is {} m)",
                      c.cyclic.amplitude, c.box.extension_length));
    if (c.shear_end == ShearEnd::critical_state)
      key("until").fail(
          "\"critical_state\" ends a monotonic shear; a cyclic shear ends after its cycles");
    if (c.shear_damping_reference == DampingReference::mean_flow)
      key("damping_reference")
          .fail(
              "\"mean_flow\" follows the mean flow of one direction; a cyclic shear reverses it "
              "(use \"absolute\")");
  } else if (!c.reload_stresses.empty()) {
    // Multi-stage loading (docs/multi-stage.md): the stages' displacements add up.
    const double total = c.shear_displacement * static_cast<double>(c.reload_stresses.size() + 1);
    if (total >= c.box.extension_length)
      where.fail(fmt::format(
          "multi-stage loading: {} stages of {} m shear the box by {} m, which "
          "needs box.extension_length > it (is {} m)",
          c.reload_stresses.size() + 1, c.shear_displacement, total, c.box.extension_length));
    const char* other = c.shear_platen == PlatenControl::fixed    ? "platen"
                        : c.shear_end == ShearEnd::critical_state ? "until"
                                                                  : nullptr;
    if (other != nullptr)
      key(other).fail(
          "multi-stage loading (shear.reload_stresses) reloads the platen's servo between its "
          "stages and shears each by shear.displacement: not with a fixed platen nor to the "
          "critical state");
    if (c.stage_end_after_peak >= c.shear_displacement)
      key("stage_end_after_peak")
          .fail(fmt::format("must be below shear.displacement ({} m), the stages' cap",
                            c.shear_displacement));
  } else if (c.shear_displacement >= c.box.extension_length) {
    where.fail(fmt::format("shear displacement {} m needs box.extension_length > it (is {} m)",
                           c.shear_displacement, c.box.extension_length));
  }
  if (c.shear_reconsolidate && c.shear_platen == PlatenControl::fixed)
    key("reconsolidate").fail("a rest under the platen's servo: not with \"platen\": \"fixed\"");
  if (c.shear_reconsolidate && !c.reload_stresses.empty())
    key("reconsolidate")
        .fail(
            "multi-stage loading holds its own reloads (shear.reload_stresses): not with "
            "reconsolidate");
  if (c.stage_end_after_peak > 0.0 && c.reload_stresses.empty())
    key("stage_end_after_peak")
        .fail("ends the stages of a multi-stage test: give shear.reload_stresses too");
}

/// Closes the object of a case's keys: the checks across its keys, its unknown keys, then the
/// checks across objects that its keys complete. In the order of the parser before the schema, so
/// that a file with several errors still reports the same first one (tests/test_case_schema.cpp).
void close_group(JsonNode& root, const std::string& group, std::optional<JsonNode>& node,
                 const CaseConfig& c) {
  if (node) {
    if (group == "consolidation" && c.consolidation.max_steps < c.consolidation.min_steps)
      node->child("max_steps").fail("must be >= min_steps");
    node->finish();
    node.reset();
  }
  if (group == "shear") {
    const auto key = [&root](const char* name) { return root.child("shear").child(name); };
    check_shear_keys(c, key, root);
  }
}

/// The checks of a target after confinement (docs/densities.md) and its generation porosity: the
/// sample's porosity if given, else kTargetGenerationPorosity.
void check_density_target(JsonNode& root, CaseConfig& c) {
  DensityTarget& t = c.target;
  if (!t.any()) return;
  const bool by_dr = t.relative_density >= 0.0;
  auto key = [&](const char* name) { return root.child("preparation").child(name); };
  const char* name = by_dr ? "target_relative_density" : "target_porosity";
  if (by_dr && t.porosity >= 0.0)
    key(name).fail("give target_porosity or target_relative_density, not both");
  if (by_dr && t.relative_density > 1.0)
    key(name).fail(fmt::format("must be in [0, 1] (got {})", t.relative_density));
  if (!t.has_limits())
    key(name).fail(
        "needs sample.void_ratio_limits ([e_min, e_max], or the gradation's table from `dem "
        "densities`), the range a target can reach");
  if (root.child("preparation").has("friction"))
    key("friction")
        .fail(fmt::format("the target after confinement (preparation.{}) sets it", name));
  if (root.has("consolidation") && root.child("consolidation").has("friction"))
    root.child("consolidation")
        .child("friction")
        .fail(fmt::format("the target after confinement (preparation.{}) sets it", name));
  const double lo = porosity_of_void_ratio(t.e_min), hi = porosity_of_void_ratio(t.e_max);
  const double n = target_porosity(t);
  if (n < lo || n > hi)
    key(name).fail(fmt::format(
        "porosity {:.4f} after confinement is out of the gradation's reach: {:.4f} to {:.4f} "
        "(e_min {:.4f}, e_max {:.4f}: sample.void_ratio_limits)",
        n, lo, hi, t.e_min, t.e_max));
  if (!root.child("sample").has("porosity")) c.specimen.porosity = kTargetGenerationPorosity;
}

/// The case of a stage of shear.protocol: `c` without its protocol, with every shear key of the
/// stage `e` read over its own.
CaseConfig stage_case(const CaseConfig& c, JsonNode& e) {
  CaseConfig s = c;
  s.shear_protocol.clear();
  for (const CaseKey& k : case_schema())
    if (k.group() == "shear" && k.key() != "protocol") read_case_key(k, e, s);
  return s;
}

/// shear.protocol (docs/protocol.md): each stage is checked as the case's shear object is (its
/// bounds, the checks across its keys, its unknown keys), and the box's travel over the stages
/// (the monotonic stages' displacements added, the widest cyclic swing on top) must stay within
/// box.extension_length.
void check_shear_protocol(JsonNode& root, const CaseConfig& c) {
  if (c.shear_protocol.empty()) return;
  JsonNode shear = root.child("shear");
  JsonNode list = shear.child("protocol");
  if (!c.reload_stresses.empty())
    shear.child("reload_stresses")
        .fail("with shear.protocol, multi-stage loading is one of its stages: give it there");
  double travel = 0.0, swing = 0.0;
  for (std::size_t k = 0; k < list.size(); ++k) {
    JsonNode e = list.at(k);
    const CaseConfig s = stage_case(c, e);
    // A check on a key the stage takes from the case's shear object names it there.
    const auto key = [&](const char* name) {
      if (e.has(name)) return e.child(name);
      return shear.has(name) ? shear.child(name) : JsonNode(e.raw(), e.file(), e.path());
    };
    check_shear_keys(s, key, e);
    e.finish();
    if (s.cyclic.amplitude > 0.0)
      swing = std::max(swing, s.cyclic.amplitude);
    else if (s.cyclic.stress_amplitude > 0.0)
      swing = std::max(swing, s.shear_displacement);
    else
      travel += s.shear_displacement * static_cast<double>(s.reload_stresses.size() + 1);
  }
  if (travel + swing >= c.box.extension_length)
    list.fail(fmt::format(
        "the stages move the upper box by up to {} m ({} m of monotonic shear, cycles of up to {} "
        "m on top), which needs box.extension_length > it (is {} m)",
        travel + swing, travel, swing, c.box.extension_length));
}

}  // namespace

CaseConfig parse_case(const nlohmann::json& doc, const std::string& file, const std::string& path) {
  JsonNode root(doc, file, path);
  if (!root.is_object()) root.fail("a case must be a JSON object");
  if (path.empty() && (root.has("matrix") || root.has("base") || root.has("samples")))
    root.fail(
        "this is a study file (it has \"matrix\", \"base\" or \"samples\"), not a case: run it "
        "with `dem study run`, see docs/study-format.md");
  CaseConfig c;
  c.name = std::filesystem::path(file).stem().string();
  // The keys in the schema's order, each object's together (case_schema.hpp).
  std::string group;  // the object being read ("": the top level)
  std::optional<JsonNode> node;
  for (const CaseKey& k : case_schema()) {
    if (k.read_elsewhere) continue;
    if (k.group() != group) {
      close_group(root, group, node, c);
      group = k.group();
      if (!group.empty()) open_group(root, group, node);
    }
    if (group.empty())
      read_case_key(k, root, c);
    else if (node)
      read_case_key(k, *node, c);
  }
  close_group(root, group, node, c);
  check_density_target(root, c);
  c.specimen.timestep_safety = c.timestep_safety;
  check_shear_protocol(root, c);
  root.finish();
  check_case_bounds(c, file, path);  // the work it implies, before any is done
  for (std::size_t k = 0; k < c.shear_protocol.size(); ++k)
    check_case_bounds(shear_stage_case(c, k), file, fmt::format("{}/shear/protocol/{}", path, k));
  return c;
}

CaseConfig shear_stage_case(const CaseConfig& c, std::size_t k) {
  if (c.shear_protocol.empty()) return c;
  JsonNode e(c.shear_protocol.at(k), c.name, fmt::format("/shear/protocol/{}", k));
  return stage_case(c, e);
}

CaseConfig load_case(const std::string& path) {
  return parse_case(load_json_file(path), path);
}

nlohmann::json case_identity_json(nlohmann::json resolved) {
  if (resolved.is_object()) resolved["max_particle_speed"] = CaseConfig{}.max_particle_speed;
  return resolved;
}

nlohmann::json case_identity_json(const CaseConfig& c) {
  return case_identity_json(case_to_json(c));
}

std::string lowered_bound_reason(const nlohmann::json& was, const CaseConfig& c) {
  const double bound = was.is_object() ? was.value("max_particle_speed", c.max_particle_speed)
                                       : c.max_particle_speed;
  if (!(bound > c.max_particle_speed)) return "";
  return fmt::format(
      "max_particle_speed: case {} ran with {:g} m/s, and a lower bound ({:g} m/s) cannot apply "
      "to what already ran; raise it again",
      c.name, bound, c.max_particle_speed);
}

nlohmann::json case_to_json(const CaseConfig& c) {
  // The keys added after cases had identities (energy_balance, density_scaling_diameter, the
  // shear stage's damping keys) are written only when off their defaults (CaseKey::written), so
  // that the identity of every case from before them stays what it was: their checkpoints and
  // finished cases stay valid.
  return case_keys_json(c, kAllKeyTags, false);
}

nlohmann::json case_to_json_all_keys(const CaseConfig& c) {
  return case_keys_json(c, kAllKeyTags, true);
}

}  // namespace gs
