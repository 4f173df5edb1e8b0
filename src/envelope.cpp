#include "envelope.hpp"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <limits>
#include <set>
#include <sstream>

#include <fmt/format.h>

#include "csv_columns.hpp"
#include "results_files.hpp"

namespace gs {
namespace {

namespace fs = std::filesystem;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDeg = 180.0 / M_PI;

/// (X^T X)^-1 from the R factor of X's Householder QR: R^-1 R^-T.
Eigen::MatrixXd inverse_normal_matrix(const Eigen::HouseholderQR<Eigen::MatrixXd>& qr,
                                      Eigen::Index p) {
  const Eigen::MatrixXd r = qr.matrixQR().topLeftCorner(p, p).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd r_inv =
      r.triangularView<Eigen::Upper>().solve(Eigen::MatrixXd::Identity(p, p));
  return r_inv * r_inv.transpose();
}

/// A normal stress [kPa] as written in column names: 50, 12.5.
std::string stress_text(double kpa) {
  return dimension_value_text(nlohmann::json(kpa));
}

}  // namespace

LeastSquares ordinary_least_squares(const Eigen::MatrixXd& X, const Eigen::VectorXd& y) {
  LeastSquares r;
  const Eigen::Index p = X.cols();
  r.n = static_cast<std::size_t>(X.rows());
  r.dof = static_cast<int>(X.rows() - p);
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(X);
  r.beta = qr.solve(y);
  r.rss = (y - X * r.beta).squaredNorm();
  const double s2 = r.dof > 0 ? r.rss / r.dof : kNaN;
  r.covariance = s2 * inverse_normal_matrix(qr, p);
  return r;
}

LeastSquares weighted_least_squares(const Eigen::MatrixXd& X, const Eigen::VectorXd& y,
                                    const Eigen::VectorXd& sd) {
  const Eigen::VectorXd w = sd.cwiseInverse();
  const Eigen::MatrixXd xw = w.asDiagonal() * X;
  const Eigen::VectorXd yw = w.cwiseProduct(y);
  LeastSquares r;
  const Eigen::Index p = X.cols();
  r.n = static_cast<std::size_t>(X.rows());
  r.dof = static_cast<int>(X.rows() - p);
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(xw);
  r.beta = qr.solve(yw);
  r.rss = (yw - xw * r.beta).squaredNorm();
  r.covariance = inverse_normal_matrix(qr, p);
  return r;
}

MohrCoulomb fit_mohr_coulomb(const std::vector<double>& sigma_kPa,
                             const std::vector<double>& tau_kPa, double confidence,
                             std::size_t min_stresses) {
  MohrCoulomb m;
  m.n = sigma_kPa.size();
  m.normal_stresses = std::set<double>(sigma_kPa.begin(), sigma_kPa.end()).size();
  m.dof = static_cast<int>(m.n) - 2;
  m.c_kPa = m.c_se_kPa = m.c_low_kPa = m.c_high_kPa = kNaN;
  m.tan_phi = m.tan_phi_se = m.cov_c_tan_phi_kPa = kNaN;
  m.phi_deg = m.phi_low_deg = m.phi_high_deg = m.phi_se_deg = kNaN;
  m.r2 = m.scatter_kPa = m.t95 = kNaN;
  if (m.n < 3 || m.normal_stresses < std::max<std::size_t>(2, min_stresses)) return m;
  m.fitted = true;
  const auto n = static_cast<Eigen::Index>(m.n);
  Eigen::MatrixXd X(n, 2);
  Eigen::VectorXd y(n);
  for (Eigen::Index k = 0; k < n; ++k) {
    X(k, 0) = 1.0;
    X(k, 1) = sigma_kPa[static_cast<std::size_t>(k)];
    y(k) = tau_kPa[static_cast<std::size_t>(k)];
  }
  const LeastSquares f = ordinary_least_squares(X, y);
  m.c_kPa = f.beta(0);
  m.tan_phi = f.beta(1);
  m.c_se_kPa = std::sqrt(f.covariance(0, 0));
  m.tan_phi_se = std::sqrt(f.covariance(1, 1));
  m.cov_c_tan_phi_kPa = f.covariance(0, 1);
  m.scatter_kPa = std::sqrt(f.rss / f.dof);
  const double tss = (y.array() - y.mean()).matrix().squaredNorm();
  m.r2 = tss > 0 ? 1.0 - f.rss / tss : kNaN;
  m.t95 = student_t_quantile(0.5 + 0.5 * confidence, f.dof);
  m.c_low_kPa = m.c_kPa - m.t95 * m.c_se_kPa;
  m.c_high_kPa = m.c_kPa + m.t95 * m.c_se_kPa;
  m.phi_deg = kDeg * std::atan(m.tan_phi);
  m.phi_low_deg = kDeg * std::atan(m.tan_phi - m.t95 * m.tan_phi_se);
  m.phi_high_deg = kDeg * std::atan(m.tan_phi + m.t95 * m.tan_phi_se);
  m.phi_se_deg = kDeg * m.tan_phi_se / (1.0 + m.tan_phi * m.tan_phi);
  return m;
}

std::optional<Dilatancy> peak_dilatancy(const std::vector<double>& shear_mm,
                                        const std::vector<double>& vertical_mm,
                                        double window_fraction) {
  const std::size_t n = std::min(shear_mm.size(), vertical_mm.size());
  if (n < 3) return std::nullopt;
  const double u0 = shear_mm.front(), u1 = shear_mm[n - 1];
  const double width = window_fraction * (u1 - u0);
  if (!(width > 0)) return std::nullopt;
  const double h = 0.5 * width, eps = 1e-9 * (u1 - u0);
  std::optional<Dilatancy> best;
  double best_slope = 0;
  std::size_t lo = 0, hi = 0;  // the rows of the window: [lo, hi)
  for (std::size_t i = 0; i < n; ++i) {
    const double uc = shear_mm[i];
    if (uc - h < u0 - eps || uc + h > u1 + eps) continue;
    while (lo < n && shear_mm[lo] < uc - h - eps) ++lo;
    if (hi < lo) hi = lo;
    while (hi < n && shear_mm[hi] <= uc + h + eps) ++hi;
    const std::size_t m = hi - lo;
    if (m < 3) continue;
    // The least-squares slope over the window, about its mean (two passes, in row order).
    double su = 0, sv = 0;
    for (std::size_t j = lo; j < hi; ++j) {
      su += shear_mm[j];
      sv += vertical_mm[j];
    }
    const double mu = su / static_cast<double>(m), mv = sv / static_cast<double>(m);
    double suu = 0, suv = 0;
    for (std::size_t j = lo; j < hi; ++j) {
      suu += (shear_mm[j] - mu) * (shear_mm[j] - mu);
      suv += (shear_mm[j] - mu) * (vertical_mm[j] - mv);
    }
    if (!(suu > 0)) continue;
    const double slope = suv / suu;
    if (!best || slope > best_slope) {
      best_slope = slope;
      best = Dilatancy{kDeg * std::atan(slope), uc, width};
    }
  }
  return best;
}

std::optional<Dilatancy> peak_dilatancy_of_file(const fs::path& timeseries_csv) {
  std::ifstream in(timeseries_csv);
  if (!in) return std::nullopt;
  std::string line;
  if (!std::getline(in, line)) return std::nullopt;
  const auto header = split_csv_line(line);
  const auto col = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    return it == header.end() ? -1 : static_cast<int>(it - header.begin());
  };
  const int cu = col("shear_disp_mm"), cv = col("vertical_disp_mm");
  if (cu < 0 || cv < 0) return std::nullopt;
  std::vector<double> u, v;
  while (std::getline(in, line)) {
    const auto f = split_csv_line(line);
    if (static_cast<int>(f.size()) <= std::max(cu, cv)) continue;
    char* end = nullptr;
    const double a = std::strtod(f[static_cast<std::size_t>(cu)].c_str(), &end);
    const double b = std::strtod(f[static_cast<std::size_t>(cv)].c_str(), &end);
    if (!std::isfinite(a) || !std::isfinite(b)) continue;
    u.push_back(a);
    v.push_back(b);
  }
  return peak_dilatancy(u, v);
}

int normal_stress_dimension(const Study& s) {
  for (std::size_t k = 0; k < s.dimensions.size(); ++k)
    if (s.dimensions[k].path == "normal_stress") return static_cast<int>(k);
  return -1;
}

std::string envelope_unavailable(const Study& s) {
  const int k = normal_stress_dimension(s);
  if (k < 0) return "the matrix has no normal_stress dimension";
  const auto& d = s.dimensions[static_cast<std::size_t>(k)];
  if (d.values.size() < 3) {
    std::string vals;
    for (const auto& v : d.values) vals += (vals.empty() ? "" : ", ") + dimension_value_text(v);
    return fmt::format(
        "the normal_stress dimension has {} value{} ({}); a Mohr-Coulomb envelope with an "
        "interval needs at least three normal stresses",
        d.values.size(), d.values.size() == 1 ? "" : "s", vals);
  }
  return "";
}

std::map<std::string, nlohmann::json> done_summaries(const Study& s, const fs::path& dir) {
  std::map<std::string, nlohmann::json> out;
  for (const auto& c : s.cases) {
    const nlohmann::json st = read_json_or_null(dir / c.id / "status.json");
    if (!st.is_object() || st.value("state", "") != "done") continue;
    nlohmann::json sum = read_json_or_null(dir / c.id / "summary.json");
    if (sum.is_object()) out[c.id] = std::move(sum);
  }
  return out;
}

std::vector<Envelope> study_envelopes(const Study& s,
                                      const std::map<std::string, nlohmann::json>& summaries,
                                      const fs::path& dir,
                                      const std::map<std::string, nlohmann::json>* counted) {
  if (counted == nullptr) counted = &summaries;
  std::vector<Envelope> out;
  const int k = normal_stress_dimension(s);
  if (k < 0) return out;
  std::set<double> stress_set;
  for (const auto& c : s.cases) stress_set.insert(1e-3 * c.config.normal_stress);
  const std::vector<double> stresses(stress_set.begin(), stress_set.end());
  std::map<std::string, std::size_t> index;
  for (const auto& c : s.cases) {
    // The group: the case id's parts without the normal stress (the sample name first).
    std::vector<std::string> parts = {c.config.sample};
    nlohmann::json params = nlohmann::json::object();
    for (std::size_t j = 0; j < s.dimensions.size(); ++j) {
      const StudyDimension& d = s.dimensions[j];
      if (static_cast<int>(j) == k) continue;
      params[d.parameter] = c.params[d.parameter];
      if (d.parameter != "sample")
        parts.push_back(d.label + dimension_value_text(c.params[d.parameter]));
    }
    const std::string group = fmt::format("{}", fmt::join(parts, "-"));
    auto [it, added] = index.try_emplace(group, out.size());
    if (added) {
      Envelope e;
      e.group = group;
      e.params = params;
      e.stresses_kPa = stresses;
      out.push_back(std::move(e));
    }
    Envelope& e = out[it->second];
    ++e.cases;
    // The critical-state counts, over every done case (a shear at the cap is questionable, and
    // left out of the fits, but counted here).
    if (const auto all = counted->find(c.id); all != counted->end()) {
      const auto reached = all->second.find("critical_state_reached");
      if (reached != all->second.end() && reached->is_boolean()) {
        ++e.critical_state_cases;
        if (reached->get<bool>())
          ++e.critical_state_reached;
        else
          e.critical_state_missed.push_back(c.id);
      }
    }
    const auto sum = summaries.find(c.id);
    if (sum == summaries.end()) continue;
    EnvelopePoint p;
    p.id = c.id;
    p.replicate = c.replicate;
    p.seed = c.seed;
    p.sigma_kPa = 1e-3 * c.config.normal_stress;
    p.peak_kPa = summary_number(sum->second, "peak_shear_stress_kPa");
    p.residual_kPa = summary_number(sum->second, "residual_shear_stress_kPa");
    p.secant_peak_deg = kDeg * std::atan(p.peak_kPa / p.sigma_kPa);
    p.dilatancy = peak_dilatancy_of_file(dir / c.id / "timeseries.csv");
    const auto reached = sum->second.find("critical_state_reached");
    if (reached != sum->second.end() && reached->is_boolean())
      p.critical_state = reached->get<bool>();
    e.points.push_back(std::move(p));
  }
  for (Envelope& e : out) {
    std::vector<double> sp, tp, sr, tr, psi_all;
    for (const auto& p : e.points) {
      if (std::isfinite(p.peak_kPa)) {
        sp.push_back(p.sigma_kPa);
        tp.push_back(p.peak_kPa);
      }
      // Of shears to the critical state, only those that reached it make phi_cs.
      if (std::isfinite(p.residual_kPa) && p.critical_state.value_or(true)) {
        sr.push_back(p.sigma_kPa);
        tr.push_back(p.residual_kPa);
      }
      if (p.dilatancy) psi_all.push_back(p.dilatancy->psi_deg);
    }
    // A fit needs three normal stresses with data, as the study needs three in its matrix.
    e.peak = fit_mohr_coulomb(sp, tp, 0.95, 3);
    e.residual = fit_mohr_coulomb(sr, tr, 0.95, 3);
    e.psi_all = mean_interval(psi_all);
    for (double sigma : e.stresses_kPa) {
      std::vector<double> sec, psi;
      for (const auto& p : e.points) {
        if (p.sigma_kPa != sigma) continue;
        if (std::isfinite(p.secant_peak_deg)) sec.push_back(p.secant_peak_deg);
        if (p.dilatancy) psi.push_back(p.dilatancy->psi_deg);
      }
      e.secant_peak.push_back(mean_interval(sec));
      e.psi.push_back(mean_interval(psi));
    }
  }
  return out;
}

std::string envelope_csv(const Study& s, const std::vector<Envelope>& envelopes) {
  const int k = normal_stress_dimension(s);
  std::string t = "group";
  for (std::size_t j = 0; j < s.dimensions.size(); ++j)
    if (static_cast<int>(j) != k) t += "," + s.dimensions[j].parameter;
  t += ",normal_stresses_kPa,cases,cases_done";
  for (const char* q : {"peak", "residual"})
    t += fmt::format(
        ",{0}_phi_deg,{0}_phi_deg_ci95_low,{0}_phi_deg_ci95_high,{0}_phi_deg_se,{0}_c_kPa,"
        "{0}_c_kPa_ci95_low,{0}_c_kPa_ci95_high,{0}_c_kPa_se,{0}_tan_phi,{0}_tan_phi_se,"
        "{0}_cov_c_tan_phi_kPa,{0}_r2,{0}_n,{0}_normal_stresses,{0}_dof,{0}_t95,{0}_scatter_kPa",
        q);
  const auto mi_cols = [](const std::string& m) {
    return fmt::format(",{0}_mean,{0}_sd,{0}_n,{0}_ci95_low,{0}_ci95_high", m);
  };
  t += mi_cols("psi_peak_deg");
  const std::vector<double> stresses =
      envelopes.empty() ? std::vector<double>{} : envelopes.front().stresses_kPa;
  for (double sg : stresses)
    t += mi_cols(fmt::format("phi_secant_peak_deg_sn{}kPa", stress_text(sg)));
  for (double sg : stresses) t += mi_cols(fmt::format("psi_peak_deg_sn{}kPa", stress_text(sg)));
  t += ",critical_state_cases,critical_state_reached,critical_state_missed\n";
  const auto mi = [](const MeanInterval& r) {
    return fmt::format(",{},{},{},{},{}", csv_number(r.mean), csv_number(r.sd), r.n,
                       csv_number(r.low), csv_number(r.high));
  };
  for (const Envelope& e : envelopes) {
    t += e.group;
    for (std::size_t j = 0; j < s.dimensions.size(); ++j)
      if (static_cast<int>(j) != k)
        t += fmt::format(",{}", dimension_value_text(e.params[s.dimensions[j].parameter]));
    std::string st;
    for (double sg : e.stresses_kPa)
      st += fmt::format("{}{}", st.empty() ? "" : ";", stress_text(sg));
    t += fmt::format(",{},{},{}", st, e.cases, e.points.size());
    for (const MohrCoulomb* m : {&e.peak, &e.residual})
      t += fmt::format(",{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                       csv_number(m->phi_deg), csv_number(m->phi_low_deg),
                       csv_number(m->phi_high_deg), csv_number(m->phi_se_deg), csv_number(m->c_kPa),
                       csv_number(m->c_low_kPa), csv_number(m->c_high_kPa), csv_number(m->c_se_kPa),
                       csv_number(m->tan_phi), csv_number(m->tan_phi_se),
                       csv_number(m->cov_c_tan_phi_kPa), csv_number(m->r2), m->n,
                       m->normal_stresses, m->fitted ? std::to_string(m->dof) : std::string(),
                       csv_number(m->t95), csv_number(m->scatter_kPa));
    t += mi(e.psi_all);
    for (const auto& r : e.secant_peak) t += mi(r);
    for (const auto& r : e.psi) t += mi(r);
    t += fmt::format(",{},{},{}\n", e.critical_state_cases, e.critical_state_reached,
                     fmt::join(e.critical_state_missed, ";"));
  }
  return t;
}

std::string envelope_points_csv(const Study& s, const std::vector<Envelope>& envelopes) {
  const int k = normal_stress_dimension(s);
  std::string t = "group,case";
  for (std::size_t j = 0; j < s.dimensions.size(); ++j)
    if (static_cast<int>(j) != k) t += "," + s.dimensions[j].parameter;
  t += ",replicate,seed,normal_stress_kPa,peak_shear_stress_kPa,residual_shear_stress_kPa,"
       "phi_secant_peak_deg,psi_peak_deg,psi_at_shear_disp_mm,critical_state_reached\n";
  for (const Envelope& e : envelopes)
    for (const EnvelopePoint& p : e.points) {
      t += e.group + "," + p.id;
      for (std::size_t j = 0; j < s.dimensions.size(); ++j)
        if (static_cast<int>(j) != k)
          t += fmt::format(",{}", dimension_value_text(e.params[s.dimensions[j].parameter]));
      t += fmt::format(",{},{},{},{},{},{},{},{},{}\n", p.replicate, p.seed,
                       csv_number(p.sigma_kPa), csv_number(p.peak_kPa), csv_number(p.residual_kPa),
                       csv_number(p.secant_peak_deg),
                       p.dilatancy ? csv_number(p.dilatancy->psi_deg) : std::string(),
                       p.dilatancy ? csv_number(p.dilatancy->at_shear_disp_mm) : std::string(),
                       p.critical_state ? (*p.critical_state ? "true" : "false") : "");
    }
  return t;
}

}  // namespace gs
