// `dem study collect`: a study's tables from its cases' summaries (summary.csv, cells.csv, the
// pivot tables, the envelopes, the time series beside them). A file of its own, apart from the
// running of cases (study_runner.cpp): it only reads the results folder (study_folder.hpp) and
// writes tables.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include <fmt/format.h>

#include "envelope.hpp"
#include "json_input.hpp"
#include "provenance.hpp"
#include "results_files.hpp"
#include "statistics.hpp"
#include "study.hpp"
#include "study_folder.hpp"
#include "study_runner.hpp"

namespace gs {

namespace fs = std::filesystem;

namespace {

/// The first columns of summary.csv, in this order when summary.json has them; every other
/// numeric top-level key of summary.json follows in alphabetical order.
const std::vector<std::string> kLeadingMetrics = {
    "peak_shear_stress_kPa",     "shear_disp_at_peak_mm",
    "residual_shear_stress_kPa", "final_vertical_disp_mm",
    "largest_contraction_mm",    "coordination_initial",
    "coordination_final",        "porosity_shear_band",
    "porosity_outside_band",     "fabric_100_160",
    "fabric_anisotropy",         "particles",
    "porosity_consolidated",     "timestep_s"};
/// The metrics with pivot tables.
const std::vector<std::string> kPivotMetrics = {"peak_shear_stress_kPa", "final_vertical_disp_mm",
                                                "coordination_final"};

struct CellRows {
  std::string id;
  const StudyCase* first = nullptr;              ///< replicate 1 (for the dimension values)
  std::vector<const nlohmann::json*> summaries;  ///< of the cases with one, in replicate order
};

/// The summaries collect reads: of the cases done with a readable summary.json, by case id; the
/// others, each with its state, to be named.
struct CollectedCases {
  std::map<std::string, nlohmann::json> summaries;
  std::vector<std::string> missing;
};

/// The cases with a summary; the others are named below.
CollectedCases read_summaries(const Study& s, const fs::path& dir) {
  CollectedCases r;
  for (const auto& c : s.cases) {
    const CaseStatus st = read_status(dir / c.id);
    nlohmann::json sum = read_json_or_null(dir / c.id / "summary.json");
    if (st.state == "done" && sum.is_object()) {
      r.summaries[c.id] = std::move(sum);
    } else {
      std::string state = st.state;
      if (state == "interrupted" || (state == "pending" && st.resumable)) state = "resumable";
      r.missing.push_back(fmt::format(
          "{} ({})", c.id,
          st.state == "done" ? std::string("done, but no readable summary.json") : state));
    }
  }
  return r;
}

/// The metric columns: every numeric top-level key of the summaries, except the names of the
/// identifying columns; kLeadingMetrics first.
std::vector<std::string> summary_metrics(const Study& s,
                                         const std::map<std::string, nlohmann::json>& summaries) {
  std::set<std::string> taken = {"case", "cell", "replicate", "seed", "wall_seconds"};
  for (const auto& d : s.dimensions) taken.insert({d.parameter, d.column});
  std::set<std::string> numeric;
  for (const auto& [id, sum] : summaries)
    for (const auto& [key, v] : sum.items())
      if (v.is_number() && !taken.count(key)) numeric.insert(key);
  std::vector<std::string> metrics;
  for (const auto& m : kLeadingMetrics)
    if (numeric.erase(m)) metrics.push_back(m);
  metrics.insert(metrics.end(), numeric.begin(), numeric.end());
  return metrics;
}

/// summary.csv: one row per case with a summary; and each such case's time series, beside the
/// tables (timeseries/<case>.csv).
void write_summary_csv(const Study& s, const fs::path& dir,
                       const std::map<std::string, nlohmann::json>& summaries,
                       const std::vector<std::string>& metrics) {
  std::string csv = "case";
  for (const auto& d : s.dimensions) csv += "," + d.column;
  csv += ",replicate,seed";
  for (const auto& m : metrics) csv += "," + m;
  csv += ",questionable,quality_reasons,wall_seconds\n";
  fs::create_directories(dir / "timeseries");
  for (const auto& c : s.cases) {
    const auto it = summaries.find(c.id);
    if (it == summaries.end()) continue;
    const nlohmann::json timing = read_json_or_null(dir / c.id / "timing.json");
    csv += c.id;
    for (const auto& d : s.dimensions) csv += "," + dimension_value_text(c.params[d.parameter]);
    csv += fmt::format(",{},{}", c.replicate, c.seed);
    for (const auto& m : metrics) csv += "," + csv_number(summary_number(it->second, m));
    // Whether the case passed its own checks, and why not (a quoted CSV field).
    const std::vector<std::string> reasons =
        it->second.value("quality_reasons", std::vector<std::string>{});
    std::string quoted = fmt::format("{}", fmt::join(reasons, "; "));
    for (std::size_t p = 0; (p = quoted.find('"', p)) != std::string::npos; p += 2)
      quoted.insert(p, 1, '"');
    csv += fmt::format(",{},\"{}\"", reasons.empty() ? 0 : 1, quoted);
    csv += "," +
           (timing.is_object() ? fmt::format("{:.1f}", timing.value("wall_seconds", 0.0))
                               : std::string()) +
           "\n";
    // The case's time series, beside the tables.
    std::ifstream in(dir / c.id / "timeseries.csv", std::ios::binary);
    std::stringstream ts;
    ts << in.rdbuf();
    write_file_atomic((dir / "timeseries" / (c.id + ".csv")).string(), ts.str());
  }
  write_file_atomic((dir / "summary.csv").string(), csv);
}

/// The cells in matrix order, each with the summaries its statistics are made of: questionable
/// cases are left out (counted in `left_out`) unless the study keeps them.
std::vector<CellRows> study_cells(const Study& s,
                                  const std::map<std::string, nlohmann::json>& summaries,
                                  std::size_t& left_out) {
  std::vector<CellRows> cells;
  for (const auto& c : s.cases) {
    if (cells.empty() || cells.back().id != c.cell) cells.push_back({c.cell, &c, {}});
    const auto it = summaries.find(c.id);
    if (it == summaries.end()) continue;
    if (!s.keep_questionable && it->second.value("questionable", false)) {
      ++left_out;
      continue;
    }
    cells.back().summaries.push_back(&it->second);
  }
  return cells;
}

/// Per cell and metric, the mean, sd and 95 % interval over the replicates.
using CellStats = std::map<std::string, std::map<std::string, MeanInterval>>;

/// cells.csv: one row per cell, the mean, sd and 95 % interval of each metric over the
/// replicates that have a summary; the statistics, for the pivot tables.
CellStats write_cells_csv(const Study& s, const fs::path& dir, const std::vector<CellRows>& cells,
                          const std::vector<std::string>& metrics) {
  CellStats stats;  // cell -> metric -> stats
  std::string cells_csv = "cell";
  for (const auto& d : s.dimensions) cells_csv += "," + d.column;
  cells_csv += ",replicates,replicates_done";
  for (const auto& m : metrics)
    cells_csv += fmt::format(",{0}_mean,{0}_sd,{0}_n,{0}_ci95_low,{0}_ci95_high", m);
  cells_csv += "\n";
  for (const auto& cell : cells) {
    cells_csv += cell.id;
    // Appended in two parts: GCC 12 warns (-Wrestrict, falsely) on "," + a temporary here.
    for (const auto& d : s.dimensions)
      cells_csv.append(",").append(dimension_value_text(cell.first->params[d.parameter]));
    cells_csv += fmt::format(",{},{}", s.replicates, cell.summaries.size());
    for (const auto& m : metrics) {
      std::vector<double> x;
      for (const nlohmann::json* sum : cell.summaries) {
        const double v = summary_number(*sum, m);
        if (std::isfinite(v)) x.push_back(v);
      }
      const MeanInterval r = mean_interval(x);
      stats[cell.id][m] = r;
      cells_csv += fmt::format(",{},{},{},{},{}", csv_number(r.mean), csv_number(r.sd), r.n,
                               csv_number(r.low), csv_number(r.high));
    }
    cells_csv += "\n";
  }
  write_file_atomic((dir / "cells.csv").string(), cells_csv);
  return stats;
}

/// One pivot table: metric `m`'s means (or, `ci`, the interval half-widths) over the first two
/// dimensions, at the values `idx` of the others.
std::string pivot_table(const Study& s, const std::vector<CellRows>& cells, CellStats& stats,
                        const std::string& m, bool ci, const std::vector<std::size_t>& idx) {
  const StudyDimension &rows = s.dimensions[0], &cols = s.dimensions[1];
  std::string t = rows.column + "\\" + cols.column;
  for (const auto& cv : cols.values) t += "," + dimension_value_text(cv);
  t += "\n";
  for (const auto& rv : rows.values) {
    t += dimension_value_text(rv);
    for (const auto& cv : cols.values) {
      std::string cell_text;
      for (const auto& cell : cells) {
        const nlohmann::json& p = cell.first->params;
        bool match = p[rows.parameter] == rv && p[cols.parameter] == cv;
        for (std::size_t k = 2; k < s.dimensions.size() && match; ++k)
          match = p[s.dimensions[k].parameter] == s.dimensions[k].values[idx[k]];
        if (!match) continue;
        const MeanInterval& r = stats[cell.id][m];
        cell_text = csv_number(ci ? r.half_width : r.mean);
      }
      t += "," + cell_text;
    }
    t += "\n";
  }
  return t;
}

/// Pivot tables of the means (and of the interval half-widths, _ci95) over the first two
/// dimensions; with more dimensions, one pair of tables per combination of the other values,
/// named by their id parts (pivot_<metric>-sn100000.csv). Their count.
int write_pivot_tables(const Study& s, const fs::path& dir, const std::vector<CellRows>& cells,
                       const std::vector<std::string>& metrics, CellStats& stats) {
  int pivots = 0;
  if (s.dimensions.size() < 2) return pivots;
  std::vector<std::size_t> idx(s.dimensions.size(), 0);  // values of dimensions 2, 3, ...
  while (true) {
    std::string suffix;
    for (std::size_t k = 2; k < s.dimensions.size(); ++k)
      suffix += "-" + s.dimensions[k].label + dimension_value_text(s.dimensions[k].values[idx[k]]);
    for (const auto& m : kPivotMetrics) {
      if (std::find(metrics.begin(), metrics.end(), m) == metrics.end()) continue;
      for (const bool ci : {false, true}) {
        write_file_atomic(
            (dir / fmt::format("pivot_{}{}{}.csv", m, ci ? "_ci95" : "", suffix)).string(),
            pivot_table(s, cells, stats, m, ci, idx));
        ++pivots;
      }
    }
    std::size_t k = s.dimensions.size();
    while (k > 2 && ++idx[k - 1] == s.dimensions[k - 1].values.size()) idx[--k] = 0;
    if (k == 2) break;
  }
  return pivots;
}

/// envelope.csv and envelope_points.csv: the Mohr-Coulomb envelopes over the normal stresses
/// (envelope.hpp), of the cases the cells are made of; the number of envelopes.
std::size_t write_envelopes(const Study& s, const fs::path& dir,
                            const std::map<std::string, nlohmann::json>& summaries) {
  std::map<std::string, nlohmann::json> judged;  // the cases the cells are made of
  for (const auto& [id, sum] : summaries)
    if (s.keep_questionable || !sum.value("questionable", false)) judged[id] = sum;
  const std::vector<Envelope> env = study_envelopes(s, judged, dir, &summaries);
  write_file_atomic((dir / "envelope.csv").string(), envelope_csv(s, env));
  write_file_atomic((dir / "envelope_points.csv").string(), envelope_points_csv(s, env));
  for (const auto& e : env)
    if (!e.peak.fitted)
      std::printf("collect: envelope %s: fewer than three normal stresses with a summary; no fit\n",
                  e.group.c_str());
  return env.size();
}

/// multi_stage_envelope.csv (docs/multi-stage.md): per cell, the Mohr-Coulomb line through the
/// stage peaks of its replicates' multi-stage tests (summary.json multi_stage), with 95 %
/// intervals over all those points; none (and a stale file removed) when no case has stages.
/// The number of cells with stage points.
std::size_t write_multi_stage_envelopes(const fs::path& dir, const std::vector<CellRows>& cells) {
  std::string t =
      "cell,cases,points,normal_stresses,phi_deg,phi_deg_ci95_low,phi_deg_ci95_high,c_kPa,"
      "c_kPa_ci95_low,c_kPa_ci95_high,r2,scatter_kPa\n";
  std::size_t rows = 0;
  for (const CellRows& cell : cells) {
    std::vector<double> sigma, tau;
    std::size_t cases = 0;
    for (const nlohmann::json* sum : cell.summaries) {
      const auto it = sum->find("multi_stage");
      if (it == sum->end() || !it->is_array()) continue;
      ++cases;
      for (const auto& st : *it) {
        sigma.push_back(st.at("normal_stress_kPa").get<double>());
        tau.push_back(st.at("peak_shear_stress_kPa").get<double>());
      }
    }
    if (cases == 0) continue;
    const MohrCoulomb m = fit_mohr_coulomb(sigma, tau, 0.95, 2);
    t += fmt::format("{},{},{},{},{},{},{},{},{},{},{},{}\n", cell.id, cases, sigma.size(),
                     m.normal_stresses, csv_number(m.phi_deg), csv_number(m.phi_low_deg),
                     csv_number(m.phi_high_deg), csv_number(m.c_kPa), csv_number(m.c_low_kPa),
                     csv_number(m.c_high_kPa), csv_number(m.r2), csv_number(m.scatter_kPa));
    ++rows;
  }
  if (rows > 0)
    write_file_atomic((dir / "multi_stage_envelope.csv").string(), t);
  else
    fs::remove(dir / "multi_stage_envelope.csv");
  return rows;
}

/// The cases collect left out, and why: questionable ones (from the cells, the pivot tables and
/// the envelopes) and those without a summary.
void print_left_out(const Study& s, std::size_t left_out, const std::vector<std::string>& missing) {
  if (left_out > 0)
    std::printf(
        "collect: %zu questionable case%s (done, but failing their own checks: summary.csv's "
        "quality_reasons) left out of cells.csv, the pivot tables and the envelopes; \"keep_"
        "questionable\": true in the study keeps them\n",
        left_out, left_out == 1 ? "" : "s");
  if (!missing.empty()) {
    std::string list;
    for (std::size_t k = 0; k < missing.size() && k < 20; ++k) list += (k ? ", " : "") + missing[k];
    if (missing.size() > 20) list += fmt::format(", and {} more", missing.size() - 20);
    std::printf(
        "collect: %zu of %zu cases have no summary yet, left out: %s; the cells are computed "
        "from the cases that have one (replicates_done and <metric>_n in cells.csv)\n",
        missing.size(), s.cases.size(), list.c_str());
  }
}

}  // namespace

int study_collect(const StudyOptions& o) {
  const Study s = load_study(o.study_file);
  const fs::path dir = results_dir(o.results, s);
  claim_results_dir(s, dir, false);
  if (!fs::exists(dir))
    throw InputError(fmt::format("{}: no results folder {} yet", o.study_file, dir.string()));
  const CollectedCases collected = read_summaries(s, dir);
  const std::map<std::string, nlohmann::json>& summaries = collected.summaries;
  const std::vector<std::string> metrics = summary_metrics(s, summaries);
  write_summary_csv(s, dir, summaries, metrics);
  std::size_t left_out = 0;
  const std::vector<CellRows> cells = study_cells(s, summaries, left_out);
  CellStats stats = write_cells_csv(s, dir, cells, metrics);
  const int pivots = write_pivot_tables(s, dir, cells, metrics, stats);
  // A stale envelope.csv goes when the study no longer has envelopes.
  const std::string no_envelope = envelope_unavailable(s);
  std::size_t envelopes = 0;
  if (no_envelope.empty()) {
    envelopes = write_envelopes(s, dir, summaries);
  } else {
    for (const char* f : {"envelope.csv", "envelope_points.csv"}) fs::remove(dir / f);
    if (!o.quiet) std::printf("collect: no envelope.csv: %s\n", no_envelope.c_str());
  }
  const std::size_t staged = write_multi_stage_envelopes(dir, cells);
  if (staged > 0 && !o.quiet)
    std::printf("collect: multi_stage_envelope.csv (%zu cells of multi-stage tests)\n", staged);
  print_left_out(s, left_out, collected.missing);
  if (!o.quiet)
    std::printf(
        "collected %zu of %zu cases (%zu cells x %d replicate%s) into %s (summary.csv, "
        "cells.csv, %d pivot tables, %stimeseries/)\n",
        summaries.size(), s.cases.size(), cells.size(), s.replicates, s.replicates == 1 ? "" : "s",
        dir.c_str(), pivots,
        no_envelope.empty() ? fmt::format("envelope.csv ({} envelopes), ", envelopes).c_str() : "");
  return 0;
}

}  // namespace gs
