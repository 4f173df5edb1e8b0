#!/usr/bin/python3
"""Compares a study run at a candidate numerical setting with the same study at the reference
setting, cell by cell and claim by claim (docs/quasistatic.md, The fastest faithful setting).

Both folders hold the same matrix (`sample` x `rolling_friction`, for instance results/paper and
a run of studies/paper-accelerated.json); the candidate may have more replicates. For every cell
and metric this writes:

- each side's n, mean and sd over its replicates;
- the difference of the means (candidate - reference) with its 95 % Welch interval (unequal
  variances, Welch-Satterthwaite degrees of freedom) and Welch's p;
- the difference and its interval in units of the pooled sd of the two sides (a standardised
  effect): `equivalent` when the whole interval lies inside +-MARGIN sd (the margin stated
  before the candidate ran; 0.5 by default), `differs` when the difference is significant with
  Holm's correction over the cell's metrics at 5 %, else `not resolved` (with the margin the
  data could show: the largest |bound| in sd units).

With --reference-report and --candidate-report (the REPORT.md files scripts/report.py wrote for
each), it also puts the claim verdicts of both side by side (the "Verdicts at a glance" tables).

Usage: /usr/bin/python3 scripts/setting_compare.py REFERENCE_DIR CANDIDATE_DIR
           [--metrics M1,M2,...] [--margin 0.5] [--reference-report FILE]
           [--candidate-report FILE] [--sample NAME] [--csv FILE] [--markdown FILE]
Exit code 2 on bad input (a folder without results, no cell in common, an unreadable report).
"""
import argparse
import math
import re
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from check_python import require  # noqa: E402 (the packages, before they are imported)

require('numpy', 'pandas', 'scipy')

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402
from scipy import stats  # noqa: E402

import results as R  # noqa: E402

DEFAULT_METRICS = [
    "peak_shear_stress_kPa", "shear_disp_at_peak_mm", "residual_shear_stress_kPa",
    "final_vertical_disp_mm", "largest_contraction_mm", "coordination_initial",
    "coordination_final", "porosity_shear_band", "porosity_outside_band", "fabric_100_160",
    "fabric_anisotropy", "porosity_consolidated"]


def read_cells(path, metrics, sample=None):
    """One row per done case: sample, rolling_friction, seed and the metrics. `sample` names the
    sample of a folder whose matrix has none (a study of one sample, committed without its
    summaries' sample field)."""
    res = R.Results(path)
    rows = []
    for _, c in res.cases.iterrows():
        s = res.summary(c.case)
        if s is None:
            continue
        row = {"sample": c["sample"] if res.has("sample") else (s.get("sample") or sample),
               "rolling_friction": float(c["rolling_friction"]) if res.has("rolling_friction")
               else float(s.get("rolling_friction")),
               "seed": int(c["seed"])}
        for m in metrics:
            row[m] = res.value(c.case, m)
        rows.append(row)
    if not rows:
        raise R.ResultsError(f"{path}: no finished case")
    return pd.DataFrame(rows)


def welch(a, b):
    """(difference b - a, its 95 % interval, Welch's p, pooled sd) of two samples; NaN where
    either has fewer than two values."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    a, b = a[np.isfinite(a)], b[np.isfinite(b)]
    if len(a) < 2 or len(b) < 2:
        return (math.nan,) * 5
    va, vb = a.var(ddof=1) / len(a), b.var(ddof=1) / len(b)
    d = b.mean() - a.mean()
    pooled = math.sqrt(((len(a) - 1) * a.var(ddof=1) + (len(b) - 1) * b.var(ddof=1))
                       / (len(a) + len(b) - 2))
    se = math.sqrt(va + vb)
    if se == 0.0:
        return d, d, d, (1.0 if d == 0 else 0.0), pooled
    dof = (va + vb) ** 2 / (va ** 2 / (len(a) - 1) + vb ** 2 / (len(b) - 1))
    t = stats.t.ppf(0.975, dof)
    p = 2.0 * stats.t.sf(abs(d) / se, dof)
    return d, d - t * se, d + t * se, p, pooled


def holm(pvalues, alpha=0.05):
    """Which of the p values Holm's step-down procedure rejects at `alpha` (NaN never)."""
    order = sorted((p, i) for i, p in enumerate(pvalues) if np.isfinite(p))
    out = [False] * len(pvalues)
    m = len(order)
    for k, (p, i) in enumerate(order):
        if p > alpha / (m - k):
            break
        out[i] = True
    return out


def compare(ref, cand, metrics, margin):
    rows = []
    cells = sorted(set(zip(ref["sample"], ref.rolling_friction))
                   & set(zip(cand["sample"], cand.rolling_friction)))
    if not cells:
        raise R.ResultsError("the two folders have no cell (sample, rolling_friction) in common")
    for sample, mu in cells:
        a = ref[(ref["sample"] == sample) & (ref.rolling_friction == mu)]
        b = cand[(cand["sample"] == sample) & (cand.rolling_friction == mu)]
        cell = []
        for m in metrics:
            d, lo, hi, p, sd = welch(a[m], b[m])
            xa, xb = a[m].dropna(), b[m].dropna()
            cell.append({"sample": sample, "rolling_friction": mu, "metric": m,
                         "n_reference": len(xa), "mean_reference": xa.mean(),
                         "sd_reference": xa.std(ddof=1),
                         "n_candidate": len(xb), "mean_candidate": xb.mean(),
                         "sd_candidate": xb.std(ddof=1), "difference": d,
                         "difference_ci95_low": lo, "difference_ci95_high": hi, "welch_p": p,
                         "pooled_sd": sd,
                         "difference_sd": d / sd if sd > 0 else math.nan,
                         "difference_sd_ci95_low": lo / sd if sd > 0 else math.nan,
                         "difference_sd_ci95_high": hi / sd if sd > 0 else math.nan})
        rejected = holm([r["welch_p"] for r in cell])
        for r, rej in zip(cell, rejected):
            bound = max(abs(r["difference_sd_ci95_low"]), abs(r["difference_sd_ci95_high"]))
            r["resolvable_margin_sd"] = bound
            if rej:
                r["verdict"] = "differs"
            elif np.isfinite(bound) and bound <= margin:
                r["verdict"] = "equivalent"
            elif np.isfinite(bound):
                r["verdict"] = "not resolved"
            else:
                r["verdict"] = "no data"
        rows += cell
    return pd.DataFrame(rows)


def read_verdicts(path):
    """claim -> (text, verdict) from a REPORT.md's "Verdicts at a glance" table."""
    try:
        text = Path(path).read_text()
    except OSError as e:
        raise R.ResultsError(f"{path}: {e.strerror}")
    out = {}
    part = text.split("### Verdicts at a glance", 1)
    if len(part) < 2:
        raise R.ResultsError(f"{path}: no \"Verdicts at a glance\" table")
    for line in part[1].splitlines()[1:]:
        if line.startswith("#"):
            break
        m = re.match(r"\| ([A-Z][0-9.]+) \| (.*?) \| (.*?) \|", line)
        if m:
            out[m.group(1)] = (m.group(2), m.group(3))
    if not out:
        raise R.ResultsError(f"{path}: the \"Verdicts at a glance\" table has no claim")
    return out


def fmt(v, digits=4):
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else f"{v:.{digits}g}"


def markdown(table, margin, verdicts):
    out = [f"Equivalence margin: +-{margin:g} pooled sd (stated before the run).", ""]
    counts = table.verdict.value_counts()
    out += ["Cell x metric verdicts: " + ", ".join(f"{k} {v}" for k, v in counts.items()) + ".",
            ""]
    out += ["| sample | mu_r | metric | reference mean (n) | candidate mean (n) | difference "
            "[95 %] | in sd [95 %] | p | verdict |", "|---|---|---|---|---|---|---|---|---|"]
    for r in table.itertuples():
        out.append(
            f"| {r.sample} | {r.rolling_friction:g} | {r.metric} | {fmt(r.mean_reference)} "
            f"({r.n_reference}) | {fmt(r.mean_candidate)} ({r.n_candidate}) | "
            f"{fmt(r.difference, 3)} [{fmt(r.difference_ci95_low, 3)}, "
            f"{fmt(r.difference_ci95_high, 3)}] | {fmt(r.difference_sd, 2)} "
            f"[{fmt(r.difference_sd_ci95_low, 2)}, {fmt(r.difference_sd_ci95_high, 2)}] | "
            f"{fmt(r.welch_p, 2)} | {r.verdict} |")
    if verdicts is not None:
        ref, cand = verdicts
        same = sum(1 for k in ref if k in cand and ref[k][1] == cand[k][1])
        out += ["", f"Claim verdicts: {same} of {len(ref)} the same.", "",
                "| claim |  | reference | candidate |", "|---|---|---|---|"]
        for k, (what, v) in ref.items():
            c = cand.get(k, ("", "missing"))[1]
            out.append(f"| {k} | {what} | {v} | {c}{'' if c == v else ' (differs)'} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("reference", help="results folder at the reference setting")
    ap.add_argument("candidate", help="results folder at the candidate setting")
    ap.add_argument("--metrics", default=",".join(DEFAULT_METRICS))
    ap.add_argument("--margin", type=float, default=0.5,
                    help="equivalence margin in pooled sds (0.5)")
    ap.add_argument("--reference-report", help="the reference's REPORT.md")
    ap.add_argument("--candidate-report", help="the candidate's REPORT.md")
    ap.add_argument("--sample", help="the sample of a folder whose cases do not name theirs")
    ap.add_argument("--csv", help="writes the cell x metric table here")
    ap.add_argument("--markdown", help="writes the tables as Markdown here")
    a = ap.parse_args(argv)
    if not a.margin > 0:
        print(f"error: --margin must be > 0 (got {a.margin})", file=sys.stderr)
        return 2
    metrics = [m for m in a.metrics.split(",") if m]
    try:
        table = compare(read_cells(a.reference, metrics, a.sample),
                        read_cells(a.candidate, metrics, a.sample), metrics, a.margin)
        verdicts = None
        if a.reference_report or a.candidate_report:
            if not (a.reference_report and a.candidate_report):
                raise R.ResultsError("give both --reference-report and --candidate-report")
            verdicts = (read_verdicts(a.reference_report), read_verdicts(a.candidate_report))
    except R.ResultsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    text = markdown(table, a.margin, verdicts)
    if a.csv:
        table.to_csv(a.csv, index=False)
    if a.markdown:
        Path(a.markdown).write_text(text)
    print(text, end="")
    return 0


if __name__ == "__main__":
    sys.exit(main())
