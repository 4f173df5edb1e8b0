"""Strength parameters of a study with a normal-stress dimension: the figures (for
scripts/figures.py) and the "Strength parameters" section (for scripts/report.py), both from the
envelope.csv and envelope_points.csv written by `dem study collect` (docs/calibration.md), read
through scripts/results.py. Nothing is refitted here except the bands drawn around the lines,
which use the fit's own covariance from envelope.csv.

Figures (each PNG and PDF):

    envelopes                 tau against sigma_n: a panel for the peak and one for the residual
                              shear stress; each group of the other dimensions (e.g. each mu_r)
                              in its colour, its replicate points, its fitted line
                              tau = c + sigma_n tan(phi) and the line's 95 % confidence band,
                              c + s tan(phi) -+ t(0.975; n - 2) sqrt(Var c + s^2 Var tan(phi) +
                              2 s Cov), over the normal stresses of the study; size (10, 4.4) in
    strength_vs_<dimension>   for each numeric dimension besides normal_stress: phi_peak,
                              phi_residual (Mohr-Coulomb angles, with their 95 % intervals) and
                              the peak dilatancy angle psi (mean over the cases with its 95 %
                              Student t interval), against the dimension, a line per combination
                              of the others; size (12, 4.4) in
"""
import math
import os

import numpy as np

MU = "\u03bc$_r$"
KINDS = (("peak", "peak shear stress"), ("residual", "residual shear stress"))


def available(res):
    env, _ = res.envelope()
    return env is not None and len(env) > 0


def sorted_envelope(res):
    """envelope.csv and envelope_points.csv, the groups sorted by their values (a calibration
    adds rolling coefficients in the order it chose them)."""
    env, pts = res.envelope()
    keys = [d.parameter for d in other_dims(res) if d.parameter in env.columns]
    if keys:
        env = env.sort_values(keys, kind="stable").reset_index(drop=True)
    return env, pts


def other_dims(res):
    return [d for d in res.dimensions if d.parameter != "normal_stress"]


def group_label(res, row):
    parts = []
    for d in other_dims(res):
        if d.parameter not in row:
            continue
        v = row[d.parameter]
        if d.parameter == "rolling_friction":
            parts.append(f"{MU} = {v:g}")
        elif d.parameter == "sample":
            parts.append(str(v))
        else:
            parts.append(f"{d.parameter} = {v:g}" if d.numeric else f"{d.parameter} = {v}")
    return ", ".join(parts) or str(row["group"])


def finite(v):
    try:
        return v is not None and math.isfinite(float(v))
    except (TypeError, ValueError):
        return False


def band(row, kind, s):
    """The fitted line and its 95 % confidence band at the normal stresses s [kPa]."""
    c, b = row[f"{kind}_c_kPa"], row[f"{kind}_tan_phi"]
    var = (row[f"{kind}_c_kPa_se"] ** 2 + s * s * row[f"{kind}_tan_phi_se"] ** 2
           + 2 * s * row[f"{kind}_cov_c_tan_phi_kPa"])
    h = row[f"{kind}_t95"] * np.sqrt(np.maximum(var, 0.0))
    line = c + b * s
    return line, line - h, line + h


def envelopes_figure(res, plt):
    env, pts = sorted_envelope(res)
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.4), layout="constrained")
    colors = plt.cm.viridis(np.linspace(0.0, 0.9, max(1, len(env))))
    smax = float(pts.normal_stress_kPa.max()) if len(pts) else 1.0
    s = np.linspace(0.0, 1.05 * smax, 200)
    for ax, (kind, what) in zip(axes, KINDS):
        for k, row in env.iterrows():
            p = pts[pts.group == row["group"]]
            col = colors[k]
            ax.plot(p.normal_stress_kPa, p[f"{kind}_shear_stress_kPa"], "o", ms=4, color=col,
                    alpha=0.8)
            if finite(row[f"{kind}_phi_deg"]):
                line, lo, hi = band(row, kind, s)
                ax.plot(s, line, color=col, lw=1.4,
                        label=f"{group_label(res, row)}: \u03c6 = {row[f'{kind}_phi_deg']:.1f}"
                        f" [{row[f'{kind}_phi_deg_ci95_low']:.1f}, "
                        f"{row[f'{kind}_phi_deg_ci95_high']:.1f}]\u00b0, c = "
                        f"{row[f'{kind}_c_kPa']:.1f} kPa (n = {int(row[f'{kind}_n'])})")
                ax.fill_between(s, lo, hi, color=col, alpha=0.15, lw=0)
            else:
                ax.plot([], [], "o", color=col, label=f"{group_label(res, row)}: no fit")
        ax.set_xlim(0, 1.05 * smax)
        ax.set_ylim(bottom=0)
        ax.set_xlabel("normal stress \u03c3$_n$ [kPa]")
        ax.set_ylabel(f"{what} \u03c4 [kPa]")
        ax.set_title(f"{kind}: \u03c4 = c + \u03c3$_n$ tan \u03c6", fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=6.5, loc="upper left")
    fig.suptitle(f"{res.name}: Mohr-Coulomb envelopes over the replicates (points: cases; "
                 "band: 95 % confidence band of the line, Student t with n - 2 dof)", fontsize=9)
    return fig


def strength_figure(res, plt, dim):
    env, _ = res.envelope()
    rest = [d for d in other_dims(res) if d.parameter != dim.parameter]
    fig, axes = plt.subplots(1, 3, figsize=(12, 4.4), layout="constrained")
    keys = [tuple(row[d.parameter] for d in rest if d.parameter in env.columns)
            for _, row in env.iterrows()]
    combos = list(dict.fromkeys(keys))
    colors = plt.cm.tab10(np.arange(max(1, len(combos))) % 10)
    panels = [("peak_phi_deg", "peak_phi_deg_ci95_low", "peak_phi_deg_ci95_high",
               "\u03c6$_{peak}$ (Mohr-Coulomb) [\u00b0]"),
              ("residual_phi_deg", "residual_phi_deg_ci95_low", "residual_phi_deg_ci95_high",
               "\u03c6$_{residual}$ (Mohr-Coulomb) [\u00b0]"),
              ("psi_peak_deg_mean", "psi_peak_deg_ci95_low", "psi_peak_deg_ci95_high",
               "peak dilatancy angle \u03c8 [\u00b0]")]
    for ax, (col, lo, hi, ylabel) in zip(axes, panels):
        for i, combo in enumerate(combos):
            rows = env[[k == combo for k in keys]].sort_values(dim.parameter)
            x = rows[dim.parameter].astype(float).to_numpy()
            y = rows[col].astype(float).to_numpy()
            el = np.nan_to_num(y - rows[lo].astype(float).to_numpy(), nan=0.0)
            eh = np.nan_to_num(rows[hi].astype(float).to_numpy() - y, nan=0.0)
            label = ", ".join(str(v) for v in combo) or None
            span = (x.max() - x.min()) if len(x) > 1 else 1.0
            ax.errorbar(x + 0.006 * span * (i - 0.5 * (len(combos) - 1)), y, yerr=[el, eh],
                        marker="o", capsize=3, color=colors[i], label=label)
        ax.set_xlabel(MU if dim.parameter == "rolling_friction" else dim.parameter)
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
        if len(combos) > 1:
            ax.legend(fontsize=7)
    fig.suptitle(f"{res.name}: strength parameters against {dim.parameter} (error bars: 95 % "
                 "intervals; \u03c6 from the fit over the replicates, \u03c8 Student t over the "
                 "cases)", fontsize=9)
    return fig


def figures(res, plt):
    """(file stem, function) of the strength figures; none without envelope.csv."""
    if not available(res):
        return []
    out = [("envelopes", lambda: envelopes_figure(res, plt))]
    for d in other_dims(res):
        if d.numeric and len(d.values) > 1:
            out.append((f"strength_vs_{d.parameter}", lambda d=d: strength_figure(res, plt, d)))
    return out


def figure_stems(res):
    if not available(res):
        return []
    return ["envelopes"] + [f"strength_vs_{d.parameter}" for d in other_dims(res)
                            if d.numeric and len(d.values) > 1]


def fmt_ci(row, col, digits=1):
    v, lo, hi = row.get(col), row.get(f"{col}_ci95_low"), row.get(f"{col}_ci95_high")
    if not finite(v):
        return "-"
    if finite(lo) and finite(hi):
        return f"{v:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"
    return f"{v:.{digits}f}"


def critical_state_lines(env, pts):
    """The lines on shears to the critical state (shear.until, docs/critical-state.md): how many
    of each group's cases reached it (the residual envelope of such a group is phi_cs, fitted over
    those alone) and which did not; none for a study that shears to a displacement."""
    if "critical_state_cases" not in env.columns or not (env.critical_state_cases > 0).any():
        return []
    out = ["", "The residual envelopes are **critical-state** envelopes (phi_cs): the shears ran "
           "until tau / sigma_n and the volume were steady over a window (docs/critical-state.md), "
           "and each fit is over the cases that reached it; the others ended at the cap, are "
           "questionable and left out of it:", "", "| group | reached the critical state | did not (at the cap) |",
           "|---|---|---|"]
    for _, r in env.iterrows():
        missed = []
        if "critical_state_missed" in env.columns and isinstance(r["critical_state_missed"], str):
            missed = [c for c in r["critical_state_missed"].split(";") if c]
        elif pts is not None and "critical_state_reached" in pts.columns:
            g = pts[pts.group == r["group"]]
            missed = [str(c) for c, v in zip(g["case"], g["critical_state_reached"])
                      if str(v).lower() == "false"]
        out.append(f"| {r['group']} | {int(r['critical_state_reached'])} of "
                   f"{int(r['critical_state_cases'])} | {', '.join(missed) if missed else '-'} |")
    return out


def section(res, figures_dir, report_dir):
    """The "Strength parameters" section of the report (markdown), or None without envelope.csv."""
    if not available(res):
        return None
    env, pts = sorted_envelope(res)
    stresses = ", ".join(str(x) for x in env.normal_stresses_kPa.iloc[0].split(";"))
    out = ["## Strength parameters", "",
           f"Mohr-Coulomb envelopes tau = c + sigma_n tan(phi) over the normal stresses "
           f"{stresses} kPa, fitted by `dem study collect` (`envelope.csv`) by least squares over "
           "every replicate point (not over cell means), with 95 % intervals from the fit's "
           "covariance and Student's t with n - 2 degrees of freedom (the interval of phi is "
           "that of tan(phi) through atan). psi is the peak dilatancy angle, atan of the largest "
           "slope of the vertical against the shear displacement, each slope a least-squares "
           "line over a window of 10 % of the shear displacement; its interval is Student t "
           "over the cases. Values: estimate [95 % interval].", ""]
    dims = [d for d in other_dims(res) if d.parameter in env.columns]
    head = [d.parameter for d in dims] + ["phi_peak [deg]", "c_peak [kPa]", "R^2 peak",
                                          "phi_residual [deg]", "c_residual [kPa]",
                                          "R^2 residual", "psi_peak [deg]", "n"]
    rows = []
    for _, r in env.iterrows():
        rows.append([str(r[d.parameter]) for d in dims] + [
            fmt_ci(r, "peak_phi_deg"), fmt_ci(r, "peak_c_kPa"),
            f"{r['peak_r2']:.3f}" if finite(r["peak_r2"]) else "-",
            fmt_ci(r, "residual_phi_deg"), fmt_ci(r, "residual_c_kPa"),
            f"{r['residual_r2']:.3f}" if finite(r["residual_r2"]) else "-",
            fmt_ci({"v": r["psi_peak_deg_mean"], "v_ci95_low": r["psi_peak_deg_ci95_low"],
                    "v_ci95_high": r["psi_peak_deg_ci95_high"]}, "v"),
            f"{int(r['peak_n'])} of {int(r['cases'])}"])
    out += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(r) + " |" for r in rows]
    # The secant angles at each normal stress: the curvature of the envelope.
    secant = [c for c in env.columns if c.startswith("phi_secant_peak_deg_sn") and
              c.endswith("_mean")]
    if secant:
        out += ["", "Secant peak angles atan(tau_peak / sigma_n) [deg] at each normal stress "
                "(mean [95 % interval] over the replicates); a fall with sigma_n is the "
                "curvature a straight envelope averages over:", ""]
        sh = [c[len("phi_secant_peak_deg_sn"):-len("kPa_mean")] for c in secant]
        out += ["| " + " | ".join([d.parameter for d in dims] + [f"{s} kPa" for s in sh]) + " |",
                "|" + "---|" * (len(dims) + len(sh))]
        for _, r in env.iterrows():
            cells = []
            for c in secant:
                base = c[:-len("_mean")]
                cells.append(fmt_ci({"v": r[c], "v_ci95_low": r[f"{base}_ci95_low"],
                                     "v_ci95_high": r[f"{base}_ci95_high"]}, "v"))
            out.append("| " + " | ".join([str(r[d.parameter]) for d in dims] + cells) + " |")
    out += critical_state_lines(env, pts)
    unfitted = [str(r["group"]) for _, r in env.iterrows() if not finite(r["peak_phi_deg"])]
    if unfitted:
        out += ["", f"No fit for {', '.join(unfitted)}: fewer than three normal stresses with a "
                "case done."]
    out.append("")
    for stem in figure_stems(res):
        png = figures_dir / f"{stem}.png"
        rel = os.path.relpath(png, report_dir)
        if png.is_file():
            out += [f"![{stem}]({rel}) ([PDF]({rel[:-4]}.pdf))", ""]
        else:
            out += [f"{stem}: not found ({rel}); run `scripts/figures.py {res.path}`.", ""]
    return "\n".join(out)
