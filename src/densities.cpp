// The limit densities of a gradation (densities.hpp, docs/densities.md).
#include "densities.hpp"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <vector>

#include <fmt/format.h>

#include "case_config.hpp"
#include "direct_shear.hpp"
#include "json_input.hpp"
#include "provenance.hpp"
#include "results_files.hpp"
#include "statistics.hpp"

namespace gs {

namespace fs = std::filesystem;

namespace {

struct Procedure {
  const char* name;  ///< "densest" or "loosest"
  double friction;
};

/// One seed's specimen of a procedure: the case with its gradation, box and protocol, generated
/// at `loose_porosity` and confined, both stages at `friction` and without rolling resistance.
CaseConfig procedure_case(const CaseConfig& base, const DensitiesOptions& o, const Procedure& p,
                          int seed) {
  CaseConfig c = base;
  c.specimen.seed = static_cast<std::uint64_t>(seed);
  c.specimen.porosity = o.loose_porosity;
  c.specimen.preparation_friction = p.friction;
  c.consolidation.friction = p.friction;
  c.consolidation.rolling_friction = 0.0;
  c.consolidation.rolling_from_case = false;
  c.target.porosity = c.target.relative_density = -1.0;  // a case's target: not these procedures'
  return c;
}

void check_options(const DensitiesOptions& o) {
  if (o.seeds < 2)
    throw InputError(fmt::format("--seeds must be >= 2 for an interval (got {})", o.seeds));
  if (!(o.loose_porosity > 0.0 && o.loose_porosity < 1.0))
    throw InputError(fmt::format("--loose-porosity must be in (0, 1) (got {})", o.loose_porosity));
  if (!(o.dense_friction >= 0.0) || !(o.loose_friction > o.dense_friction))
    throw InputError(
        fmt::format("--dense-friction must be >= 0 and --loose-friction above it (got {} and {})",
                    o.dense_friction, o.loose_friction));
}

}  // namespace

int densities_command(const DensitiesOptions& o) {
  check_options(o);
  const CaseConfig base = load_case(o.case_file);  // bad input: refused before anything runs
  const Procedure procedures[] = {{"densest", o.dense_friction}, {"loosest", o.loose_friction}};
  std::string rows =
      "procedure,friction,seed,porosity_generated,porosity,void_ratio,coordination,"
      "coordination_mech,normal_stress_kPa,converged,consolidation_steps\n";
  std::string summary =
      "procedure,friction,n,porosity_mean,porosity_sd,porosity_ci95_low,porosity_ci95_high,"
      "void_ratio_mean,void_ratio_ci95_low,void_ratio_ci95_high,unconverged\n";
  std::vector<MeanInterval> e(2);
  for (int k = 0; k < 2; ++k) {
    const Procedure& p = procedures[k];
    std::vector<double> n, v;
    int unconverged = 0;
    for (int seed = 1; seed <= o.seeds; ++seed) {
      const CaseConfig c = procedure_case(base, o, p, seed);
      if (!o.quiet)
        std::fprintf(stderr, "densities: %s (friction %g), seed %d of %d\n", p.name, p.friction,
                     seed, o.seeds);
      const ConfinedSpecimen s = confined_specimen(c, o.cache_dir, !o.quiet);
      const nlohmann::json& cons = s.records.at("consolidate");
      const double porosity = cons.at("porosity").get<double>();
      const bool converged = cons.at("converged").get<bool>();
      unconverged += converged ? 0 : 1;
      n.push_back(porosity);
      v.push_back(porosity / (1.0 - porosity));
      rows += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", p.name, p.friction, seed,
                          csv_number(s.records.at("prepare").at("porosity_reached").get<double>()),
                          csv_number(porosity), csv_number(v.back()),
                          csv_number(cons.at("coordination").get<double>()),
                          csv_number(cons.at("coordination_mech").get<double>()),
                          csv_number(cons.at("normal_stress_kPa").get<double>()),
                          converged ? "true" : "false", cons.at("steps").get<std::int64_t>());
    }
    const MeanInterval mn = mean_interval(n);
    e[k] = mean_interval(v);
    summary += fmt::format("{},{},{},{},{},{},{},{},{},{},{}\n", p.name, p.friction, mn.n,
                           csv_number(mn.mean), csv_number(mn.sd), csv_number(mn.low),
                           csv_number(mn.high), csv_number(e[k].mean), csv_number(e[k].low),
                           csv_number(e[k].high), unconverged);
  }
  fs::create_directories(o.out);
  write_file_atomic((fs::path(o.out) / "densities.csv").string(), rows);
  write_file_atomic((fs::path(o.out) / "densities_summary.csv").string(), summary);
  std::printf(
      "%s: sample %s, box %.3g x %.3g mm, %.0f kPa, %d seeds each\n"
      "  densest (friction %g): e_min = %.4f [%.4f, %.4f]\n"
      "  loosest (friction %g): e_max = %.4f [%.4f, %.4f]\n"
      "  Dr = (e_max - e) / (e_max - e_min); tables in %s (densities.csv, "
      "densities_summary.csv)\n"
      "  reachable after confinement: porosity %.4f to %.4f; a case targets a state in it with\n"
      "  \"sample\": {..., \"void_ratio_limits\": \"%s\"} and \"preparation\": "
      "{\"target_relative_density\": ...} (docs/densities.md)\n",
      o.case_file.c_str(), base.sample.c_str(), 1e3 * base.box.length, 1e3 * base.box.height,
      1e-3 * base.normal_stress, o.seeds, o.dense_friction, e[0].mean, e[0].low, e[0].high,
      o.loose_friction, e[1].mean, e[1].low, e[1].high, o.out.c_str(),
      porosity_of_void_ratio(e[0].mean), porosity_of_void_ratio(e[1].mean), o.out.c_str());
  return 0;
}

}  // namespace gs
