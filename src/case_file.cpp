// A case file read and written by the schema (case_schema.cpp): parse_case, case_to_json and
// the case's identity. Beside case_config.cpp, which holds the case itself, so that the schema
// (which knows the case) sits between the two.
#include "case_config.hpp"

#include <filesystem>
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
  if (group == "shear" && c.cyclic.amplitude > 0.0 && c.cyclic.stress_amplitude > 0.0)
    root.child("shear")
        .child("cyclic_stress_amplitude")
        .fail(
            "a cyclic shear is displacement- or stress-controlled: give cyclic_amplitude or "
            "cyclic_stress_amplitude, not both");
  if (group == "shear" && c.cyclic.any() && !c.reload_stresses.empty())
    root.child("shear")
        .child("reload_stresses")
        .fail("multi-stage loading is a monotonic shear: not with shear.cyclic_amplitude");
  if (group == "shear" && c.cyclic.any()) {
    // A cyclic shear (docs/cyclic.md): the amplitude (stress-controlled: the displacement, its
    // cap) reaches out.
    if (c.cyclic.stress_amplitude > 0.0 && c.shear_displacement >= c.box.extension_length)
      root.fail(
          fmt::format("shear displacement {} m (the cap on |u| of a stress-controlled cyclic "
                      "shear) needs box.extension_length > it (is {} m)",
                      c.shear_displacement, c.box.extension_length));
    if (c.cyclic.amplitude >= c.box.extension_length)
      root.fail(fmt::format("shear cyclic_amplitude {} m needs box.extension_length > it (is {} m)",
                            c.cyclic.amplitude, c.box.extension_length));
    if (c.shear_end == ShearEnd::critical_state)
      root.child("shear").child("until").fail(
          "\"critical_state\" ends a monotonic shear; a cyclic shear ends after its cycles");
    if (c.shear_damping_reference == DampingReference::mean_flow)
      root.child("shear")
          .child("damping_reference")
          .fail(
              "\"mean_flow\" follows the mean flow of one direction; a cyclic shear reverses it "
              "(use \"absolute\")");
  } else if (group == "shear" && !c.reload_stresses.empty()) {
    // Multi-stage loading (docs/multi-stage.md): the stages' displacements add up.
    const double total = c.shear_displacement * static_cast<double>(c.reload_stresses.size() + 1);
    if (total >= c.box.extension_length)
      root.fail(fmt::format(
          "multi-stage loading: {} stages of {} m shear the box by {} m, which "
          "needs box.extension_length > it (is {} m)",
          c.reload_stresses.size() + 1, c.shear_displacement, total, c.box.extension_length));
    const char* other = c.shear_platen == PlatenControl::fixed    ? "platen"
                        : c.shear_end == ShearEnd::critical_state ? "until"
                                                                  : nullptr;
    if (other != nullptr)
      root.child("shear").child(other).fail(
          "multi-stage loading (shear.reload_stresses) reloads the platen's servo between its "
          "stages and shears each by shear.displacement: not with a fixed platen nor to the "
          "critical state");
    if (c.stage_end_after_peak >= c.shear_displacement)
      root.child("shear")
          .child("stage_end_after_peak")
          .fail(fmt::format("must be below shear.displacement ({} m), the stages' cap",
                            c.shear_displacement));
  } else if (group == "shear" && c.shear_displacement >= c.box.extension_length) {
    root.fail(fmt::format("shear displacement {} m needs box.extension_length > it (is {} m)",
                          c.shear_displacement, c.box.extension_length));
  }
  if (group == "shear" && c.stage_end_after_peak > 0.0 && c.reload_stresses.empty())
    root.child("shear")
        .child("stage_end_after_peak")
        .fail("ends the stages of a multi-stage test: give shear.reload_stresses too");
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
  root.finish();
  check_case_bounds(c, file, path);  // the work it implies, before any is done
  return c;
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
