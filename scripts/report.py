#!/usr/bin/python3
"""REPORT.md for a granshear study: setup, run time, tables, figures, and the paper's conclusions
checked one by one against the data.

Usage:
    /usr/bin/python3 scripts/report.py RESULTS_DIR [--paper-study-file FILE] [--out FILE]
                                       [--figures DIR]

RESULTS_DIR is a results folder of `dem study run` whose cases have a `sample` and a
`rolling_friction` parameter (study.json, summary.csv, pivot_*.csv, <case>/summary.json,
config.resolved.json, timing.json, status.json, provenance.json, final.h5). The report goes to
--out (default RESULTS_DIR/REPORT.md) and links the PNGs of --figures (default
RESULTS_DIR/figures, made by scripts/figures.py). --paper-study-file (default studies/paper.json
of this repository, if present) is the study that reproduces the paper at full size; the report
compares this study's setup with it, and takes the paper's particle counts from its sample
library.

Each claim of the paper (the abstract and the three numbered conclusions) is tested on the data
with a stated rule and gets a verdict: "reproduced", "partly reproduced" or "not reproduced"
("not evaluated" only when the data needed are missing). A trend over mu_r is "reproduced" when
it is strictly monotonic for every sample, "not reproduced" when no sample shows it even overall
(last value beyond the first and Spearman rank correlation of the right sign), and "partly
reproduced" otherwise; a comparison between samples counts the mu_r values where it holds (all,
none, or some). Every verdict short of "reproduced" comes with a computed "Likely reason", marked
for the maintainers to confirm or edit. Reading final.h5 needs h5py; without it the force chain
claims are "not evaluated".
"""
import argparse
import datetime
import json
import os
import sys
from pathlib import Path

import numpy as np
import pandas as pd

try:
    import h5py
except ImportError:  # the force chain checks are then "not evaluated"
    h5py = None

REPO = Path(__file__).resolve().parent.parent
REPRODUCED, PARTLY, NOT, NOT_EVALUATED = ("reproduced", "partly reproduced", "not reproduced",
                                          "not evaluated")
SAMPLE_LABELS = {"fine": "Sample 1 (fine)", "coarse": "Sample 2 (coarse)",
                 "sample3": "Sample 3"}
# The paper's values (Table 1, Table 2 and the protocol), in the units of config.resolved.json.
PAPER_SETUP = {
    "box.length": 0.045, "box.height": 0.020, "normal_stress": 150e3,
    "shear.speed": 0.005, "shear.displacement": 0.002, "density": 2670.0,
    "local_damping": 0.7, "sample.porosity": 0.15,
    "contact.ball_ball.normal_stiffness": 1.5e8, "contact.ball_ball.shear_stiffness": 1.0e8,
    "contact.ball_ball.friction": 0.5, "contact.ball_wall.friction": 0.0,
}
PAPER_PARTICLES = {"fine": 15561, "coarse": 3865, "sample3": 22789}
PAPER_MU = [0.0, 0.1, 0.2, 0.3, 0.4]
FIGURES = [
    ("fig04_shear_stress", "Fig. 4: shear stress vs shear displacement"),
    ("fig05_peak_shear_stress", "Fig. 5: peak shear stress vs mu_r"),
    ("fig07_vertical_displacement", "Fig. 7: vertical vs shear displacement"),
    ("fig08_final_vertical_disp", "Fig. 8: vertical displacement after shearing vs mu_r"),
    ("fig09_coordination", "Fig. 9: coordination number vs shear displacement"),
    ("fig10_final_coordination", "Fig. 10: coordination number after shearing vs mu_r"),
    ("fig11_force_chains", "Fig. 11: force chain networks after shearing"),
    ("fig12_fabric_roses", "Fig. 12: contact normal fabric after shearing"),
    ("fig13_porosity_maps", "Fig. 13: porosity after shearing"),
]


# --- small helpers -------------------------------------------------------------------------------


def read_json(path):
    try:
        return json.loads(Path(path).read_text())
    except (OSError, ValueError):
        return None


def fmt(v, digits=4):
    if v is None or (isinstance(v, float) and not np.isfinite(v)):
        return "-"
    if isinstance(v, (bool, np.bool_)):
        return "yes" if v else "no"
    if isinstance(v, (int, np.integer)):
        return f"{v:,}" if abs(v) >= 10000 else str(v)
    if isinstance(v, (float, np.floating)):
        if float(v).is_integer() and abs(v) < 1e6:
            return fmt(int(v))
        return f"{v:.{digits}g}"
    return str(v)


def md_table(header, rows):
    def cell(x):
        return (x if isinstance(x, str) else fmt(x)).replace("|", "\\|")
    lines = ["| " + " | ".join(cell(h) for h in header) + " |",
             "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def flatten(d, prefix=""):
    out = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, key + "."))
        else:
            out[key] = v
    return out


def sentences(*parts):
    """Joins text parts into sentences, each starting with a capital and ending with a stop."""
    out = []
    for p in parts:
        p = p.strip()
        if p:
            p = p[0].upper() + p[1:]
            out.append(p if p.endswith(".") else p + ".")
    return " ".join(out)


def spearman(x, y):
    rx, ry = pd.Series(x).rank().to_numpy(), pd.Series(y).rank().to_numpy()
    if rx.std() == 0 or ry.std() == 0:
        return 0.0
    return float(np.corrcoef(rx, ry)[0, 1])


def combine(verdicts):
    v = [x for x in verdicts if x != NOT_EVALUATED]
    if not v:
        return NOT_EVALUATED
    if all(x == REPRODUCED for x in v):
        return REPRODUCED
    if all(x == NOT for x in v):
        return NOT
    return PARTLY


# --- the data of a study -------------------------------------------------------------------------


class StudyData:
    """Everything the report reads, by sample and mu_r."""

    def __init__(self, results):
        self.results = Path(results)
        self.meta = read_json(self.results / "study.json")
        if not self.meta or not self.meta.get("cases"):
            raise SystemExit(f"error: {self.results}/study.json: missing or without cases")
        cases = self.meta["cases"]
        if any("sample" not in c["params"] or "rolling_friction" not in c["params"]
               for c in cases):
            raise SystemExit("error: the cases need both a 'sample' and a 'rolling_friction' "
                             "parameter")
        self.name = self.meta.get("name", self.results.name)
        self.study_file = read_json(self.meta["file"]) if self.meta.get("file") else None
        order = {d["parameter"]: d["values"] for d in (self.study_file or {}).get("matrix", [])
                 if isinstance(d, dict) and "parameter" in d}
        samples = []
        for c in cases:
            if c["params"]["sample"] not in samples:
                samples.append(c["params"]["sample"])
        if "sample" in order:
            samples.sort(key=lambda s: order["sample"].index(s) if s in order["sample"] else 99)
        self.samples = samples
        self.mus = sorted({float(c["params"]["rolling_friction"]) for c in cases})
        self.other_params = sorted({k for c in cases for k in c["params"]} -
                                   {"sample", "rolling_friction"})
        first = {k: next(c["params"][k] for c in cases if k in c["params"])
                 for k in self.other_params}
        self.grid = {}
        for c in cases:
            p = c["params"]
            if all(p.get(k) == v for k, v in first.items()):
                self.grid[(p["sample"], float(p["rolling_friction"]))] = c["id"]
        self.fixed_other = first
        self.summary_csv = self._read_csv("summary.csv")
        self.case_summary = {cid: read_json(self.results / cid / "summary.json")
                             for cid in self.grid.values()}
        self.timing = {cid: read_json(self.results / cid / "timing.json")
                       for cid in self.grid.values()}
        self.status = {cid: read_json(self.results / cid / "status.json")
                       for cid in self.grid.values()}
        self.done = [cid for cid, s in self.case_summary.items() if s]
        self.config = next((read_json(self.results / cid / "config.resolved.json")
                            for cid in self.done), None) or {}
        self.provenances = {cid: read_json(self.results / cid / "provenance.json") or {}
                            for cid in self.done}
        self.provenance = next((v for v in self.provenances.values() if v), None) or {}
        self._chains = {}

    def _read_csv(self, name):
        try:
            return pd.read_csv(self.results / name)
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
            return None

    def summary(self, sample, mu):
        return self.case_summary.get(self.grid.get((sample, mu))) or None

    def get(self, sample, mu, key):
        """A value of <case>/summary.json (dotted key), else of summary.csv, else None."""
        s = self.summary(sample, mu)
        v = s
        for part in key.split("."):
            v = v.get(part) if isinstance(v, dict) else None
        if v is None and self.summary_csv is not None and key in self.summary_csv.columns:
            row = self.summary_csv[self.summary_csv["case"] == self.grid.get((sample, mu))]
            v = row[key].iloc[0] if len(row) else None
        return None if v is None else float(v)

    def series(self, key_or_fn):
        """{sample: array over self.mus} of a summary key or of fn(sample, mu); NaN if missing."""
        fn = key_or_fn if callable(key_or_fn) else (lambda s, m: self.get(s, m, key_or_fn))
        out = {}
        for s in self.samples:
            vals = [fn(s, m) if (s, m) in self.grid else None for m in self.mus]
            out[s] = np.array([np.nan if v is None else v for v in vals], dtype=float)
        return out

    def timeseries(self, sample, mu):
        cid = self.grid.get((sample, mu))
        for path in (self.results / "timeseries" / f"{cid}.csv",
                     self.results / str(cid) / "timeseries.csv"):
            try:
                return pd.read_csv(path)
            except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
                continue
        return None

    def chains(self, sample, mu):
        """Force chain measures of <case>/final.h5 (None if unreadable)."""
        key = (sample, mu)
        if key not in self._chains:
            self._chains[key] = self._read_chains(sample, mu)
        return self._chains[key]

    def _read_chains(self, sample, mu):
        cid, s = self.grid.get((sample, mu)), self.summary(sample, mu)
        cfg = read_json(self.results / str(cid) / "config.resolved.json")
        if h5py is None or not s or not cfg:
            return None
        try:
            with h5py.File(self.results / cid / "final.h5", "r") as f:
                fn = f["contacts/normal_force"][:]
                cp = f["contacts/contact_point"][:, :2] * 1e3
                n = f["contacts/normal"][:, :2]
                radius = f["particles/radius"][:] * 1e3
        except (OSError, KeyError):
            return None
        if len(fn) < 2:
            return None
        yc = 1e3 * cfg["box"]["height"] * cfg["box"]["shear_plane_fraction"]
        w = 1e3 * cfg["output"]["shear_band_half_width"]
        band = np.abs(cp[:, 1] - yc) <= w
        strong = fn > fn.mean()
        x0, _, x1, _ = s["stages"]["final"]["region_mm"]
        left = cp[:, 0] < 0.5 * (x0 + x1)
        phi = np.einsum("k,ki,kj->ij", fn, n, n) / fn.sum()
        ev = np.linalg.eigvalsh(phi)
        return {
            "contacts": len(fn),
            # share of strong contacts in the band, relative to the share of all contacts there
            "strong_band_ratio": (band & strong).sum() / max(strong.sum(), 1) / max(band.mean(),
                                                                                     1e-12),
            "strong_left_right": (strong & left).sum() / max((strong & ~left).sum(), 1),
            "force_anisotropy": 2.0 * (ev[1] - ev[0]),
            "strong_force_share": fn[strong].sum() / fn.sum(),
            "d50_mm": float(np.median(2 * radius)),
            "band_width_mm": 2 * w,
        }


# --- the checks ----------------------------------------------------------------------------------


class Check:
    """One claim of the paper tested on the data."""

    def __init__(self, cid, claim, rule, verdict, evidence, reason=""):
        self.cid, self.claim, self.rule = cid, claim, rule
        self.verdict, self.evidence, self.reason = verdict, evidence, reason
        self.key_numbers = ""

    def markdown(self):
        out = [f"#### {self.cid}. {self.claim}", "",
               f"**Verdict: {self.verdict}.** Rule: {self.rule}", "", self.evidence, ""]
        if self.verdict not in (REPRODUCED,):
            out += [f"Likely reason (computed; maintainers, confirm or edit): {self.reason}", ""]
        return "\n".join(out)


def mu_header(data):
    return [f"mu_r = {m:g}" for m in data.mus]


def trend_check(data, cid, claim, values, direction, what, digits=4):
    """values: {sample: array over mu}; direction +1 (increase) or -1 (decrease)."""
    rows, scores, against = [], [], []
    for s in data.samples:
        v = values[s]
        ok = np.isfinite(v)
        x, y = np.array(data.mus)[ok], v[ok]
        if len(y) < 2:
            rows.append([label(s)] + [fmt(a, digits) for a in v] + ["-", "-", "too few cases"])
            continue
        d = np.diff(y) * direction
        against += [(abs(d[k]), f"{label(s)} mu_r {x[k]:g} -> {x[k + 1]:g}: "
                     f"{fmt(y[k + 1] - y[k], 3)}") for k in range(len(d)) if d[k] <= 0]
        score = 2 if np.all(d > 0) else (1 if (y[-1] - y[0]) * direction > 0 and
                                         spearman(x, y) * direction > 0 else 0)
        scores.append(score)
        rows.append([label(s)] + [fmt(a, digits) for a in v] +
                    [fmt(y[-1] - y[0], 3), f"{spearman(x, y):+.2f}",
                     ["no", "overall, not monotonic", "monotonic"][score]])
    if not scores:
        verdict = NOT_EVALUATED
    elif min(scores) == 2:
        verdict = REPRODUCED
    elif max(scores) == 0:
        verdict = NOT
    else:
        verdict = PARTLY
    word = "increase" if direction > 0 else "decrease"
    header = ["sample"] + mu_header(data) + ["last - first", "Spearman", f"{word}s?"]
    rule = (f"{what} must {word} strictly with mu_r for every sample (overall {word}: last "
            f"beyond first and Spearman rank correlation {'> 0' if direction > 0 else '< 0'}).")
    evidence = md_table(header, rows)
    if against:
        evidence += "\n\nSteps against the trend: " + "; ".join(t for _, t in against) + "."
    c = Check(cid, claim, rule, verdict, evidence)
    c.key_numbers = "; ".join(f"{label(s)}: {fmt(values[s][0], 3)} -> {fmt(values[s][-1], 3)}"
                              for s in data.samples)
    c.largest_reversal = max((a for a, _ in against), default=0.0)
    return c


def compare_check(data, cid, claim, values, pairs, what, digits=4):
    """pairs: [(a, relation, b)] with relation ">" or "<", to hold at each mu_r."""
    rows, hits, total, keys = [], 0, 0, []
    for a, rel, b in pairs:
        if a is None or b is None:
            continue
        va, vb = values[a], values[b]
        ok = np.isfinite(va) & np.isfinite(vb)
        holds = ((va > vb) if rel == ">" else (va < vb)) & ok
        hits += int(holds.sum())
        total += int(ok.sum())
        keys.append(f"{label(a)} {rel} {label(b)} at {int(holds.sum())}/{int(ok.sum())}")
        rows.append([f"{label(a)} {rel} {label(b)}"] +
                    [f"{fmt(x, digits)} vs {fmt(y, digits)} ({'yes' if h else 'no'})"
                     if o else "-" for x, y, h, o in zip(va, vb, holds, ok)] +
                    [f"{int(holds.sum())}/{int(ok.sum())}"])
    verdict = (NOT_EVALUATED if total == 0 else REPRODUCED if hits == total else
               NOT if hits == 0 else PARTLY)
    rule = f"{what} must hold at every mu_r (holds at {hits} of {total})."
    c = Check(cid, claim, rule, verdict, md_table(["comparison"] + mu_header(data) + ["holds"],
                                                  rows) if rows else "The samples are missing.")
    c.key_numbers = "; ".join(keys) + " mu_r values" if keys else "samples missing"
    return c


def label(s):
    return SAMPLE_LABELS.get(s, str(s))


def gains_check(data, cid, claim, peak):
    """The gain in peak stress per step of mu_r gets smaller: the first half of the mu_r range
    gives more than the second half (and, for a full reproduction, the steps never grow)."""
    rows, scores = [], []
    for s in data.samples:
        v = peak[s]
        if not np.all(np.isfinite(v)) or len(v) < 3:
            rows.append([label(s), "-", "-", "-", "missing cases"])
            continue
        inc = np.diff(v)
        h = len(inc) // 2
        first, second = inc[:h].sum(), inc[-h:].sum()
        score = 2 if np.all(np.diff(inc) <= 0) else (1 if first > second else 0)
        scores.append(score)
        rows.append([label(s), ", ".join(f"{x:+.1f}" for x in inc), fmt(first, 3),
                     fmt(second, 3), ["no", "first half > second half", "every step smaller"]
                     [score]])
    verdict = (NOT_EVALUATED if not scores else REPRODUCED if min(scores) == 2 else
               NOT if max(scores) == 0 else PARTLY)
    h = (len(data.mus) - 1) // 2
    rule = ("the steps of peak stress between neighbouring mu_r must shrink (every step no larger "
            "than the one before: reproduced; the gain over the first half of the mu_r range "
            f"(mu_r {data.mus[0]:g} to {data.mus[h]:g}) larger than over the last half "
            f"({data.mus[-1 - h]:g} to {data.mus[-1]:g}): partly).")
    c = Check(cid, claim, rule, verdict,
              md_table(["sample", "steps [kPa]", "gain, first half [kPa]",
                        "gain, last half [kPa]", "diminishing?"], rows))
    c.key_numbers = "; ".join(f"{r[0]}: {r[1]}" for r in rows)
    return c


def pairwise_case_check(data, cid, claim, a_key, b_key, what):
    """In how many cases does value a exceed value b (both per case)?"""
    rows, hits, total = [], 0, 0
    for s in data.samples:
        cells = []
        for m in data.mus:
            a, b = a_key(s, m), b_key(s, m)
            if a is None or b is None:
                cells.append("-")
                continue
            total += 1
            hits += a > b
            cells.append(f"{a:+.4f} vs {b:+.4f} ({'yes' if a > b else 'no'})")
        rows.append([label(s)] + cells)
    verdict = (NOT_EVALUATED if total == 0 else REPRODUCED if hits == total else
               NOT if hits == 0 else PARTLY)
    c = Check(cid, claim, f"{what} (holds in {hits} of {total} cases).", verdict,
              md_table(["sample"] + mu_header(data), rows))
    c.key_numbers = f"holds in {hits}/{total} cases"
    return c


# --- facts for the likely reasons ----------------------------------------------------------------


class Facts:
    """Numbers that explain a failed check: specimen size, shear length, scatter, density."""

    def __init__(self, data, paper):
        self.data, self.paper = data, paper
        cfg = flatten(data.config) if data.config else {}
        self.length_mm = 1e3 * cfg.get("box.length", np.nan)
        self.disp_mm = 1e3 * cfg.get("shear.displacement", np.nan)
        self.paper_disp_mm = 1e3 * paper["setup"].get("shear.displacement", np.nan)
        self.n = {s: self._first(s, "particles") for s in data.samples}
        self.d50 = {s: self._first(s, "specimen.d50_mm") for s in data.samples}
        self.peak_at_end = [(s, m) for (s, m) in data.grid
                            if (data.get(s, m, "shear_disp_at_peak_mm") or 0) >= 0.95 *
                            self.disp_mm]
        self.noise = self._stress_noise()
        self.nc = {s: self._mean(s, "porosity_consolidated") for s in data.samples}

    def _first(self, s, key):
        return next((data_v for m in self.data.mus
                     if (data_v := self.data.get(s, m, key)) is not None), None)

    def _mean(self, s, key):
        v = [self.data.get(s, m, key) for m in self.data.mus]
        v = [x for x in v if x is not None]
        return float(np.mean(v)) if v else None

    def _stress_noise(self):
        """Mean over cases of the std of tau over the second half of shear [kPa]."""
        stds = []
        for (s, m) in self.data.grid:
            ts = self.data.timeseries(s, m)
            if ts is not None and len(ts) > 4:
                tail = ts[ts.shear_disp_mm >= 0.5 * ts.shear_disp_mm.max()]
                stds.append(tail.shear_stress_kPa.std())
        return float(np.mean(stds)) if stds else None

    def small(self):
        parts = []
        for s in self.data.samples:
            n, p, d = self.n[s], self.paper["particles"].get(s), self.d50[s]
            txt = f"{label(s)} {fmt(n)} disks"
            if p:
                txt += f" (paper {p:,})"
            if d and np.isfinite(self.length_mm):
                txt += f", {self.length_mm / d:.0f} d50 across the box"
            parts.append(txt)
        return "the specimens are small: " + "; ".join(parts)

    def short(self):
        txt = f"the shear stops at {fmt(self.disp_mm, 3)} mm"
        if np.isfinite(self.paper_disp_mm):
            txt += f" (paper {fmt(self.paper_disp_mm, 3)} mm)"
        k = len(self.peak_at_end)
        if k:
            txt += (f", and {k} of {len(self.data.grid)} cases reach their peak in the last 5 % of "
                    "the test (" + ", ".join(f"{label(s)} mu_r {m:g}" for s, m in
                                             sorted(self.peak_at_end)) + ")")
        return txt

    def scatter(self, reversal=None):
        if self.noise is None:
            return ""
        txt = (f"the shear stress of one case fluctuates by {self.noise:.1f} kPa (std over the "
               "second half of the test, mean over the cases)")
        if reversal:
            txt += (f", {'more' if self.noise > reversal else 'less'} than the largest step "
                    f"against the trend ({reversal:.1f} kPa)")
        return txt + "; one specimen per sample does not average this out"

    def z_scatter(self, reversal=None):
        stds = []
        for (s, m) in self.data.grid:
            ts = self.data.timeseries(s, m)
            if ts is not None and len(ts) > 4:
                stds.append(ts[ts.shear_disp_mm >= 0.5 * ts.shear_disp_mm.max()].coordination.std())
        if not stds:
            return ""
        txt = (f"Z of one case fluctuates by {np.mean(stds):.3f} (std over the second half of the "
               "test, mean over the cases)")
        if reversal:
            txt += (f", {'more' if np.mean(stds) > reversal else 'less'} than the largest step "
                    f"against the trend ({reversal:.3f})")
        return txt

    def density(self):
        parts = [f"{label(s)} {self.nc[s]:.3f}" for s in self.data.samples if self.nc[s]]
        return ("the porosity after consolidation (mean over mu_r) is " + ", ".join(parts) +
                ": a denser specimen is stronger and more dilatant")


# --- building the checks -------------------------------------------------------------------------


def roles(data):
    """Which sample plays fine, coarse and sample 3: by name, else by d50 and Dmax/Dmin."""
    r = {k: k for k in ("fine", "coarse", "sample3") if k in data.samples}
    if len(r) == 3 or len(data.samples) < 3:
        return {k: r.get(k) for k in ("fine", "coarse", "sample3")}
    stats = {}
    for s in data.samples:
        d50 = next((data.get(s, m, "specimen.d50_mm") for m in data.mus
                    if data.get(s, m, "specimen.d50_mm")), None)
        lo = next((data.get(s, m, "specimen.d_min_mm") for m in data.mus
                   if data.get(s, m, "specimen.d_min_mm")), None)
        hi = next((data.get(s, m, "specimen.d_max_mm") for m in data.mus
                   if data.get(s, m, "specimen.d_max_mm")), None)
        if d50 and lo and hi:
            stats[s] = (d50, hi / lo)
    if len(stats) < 3:
        return {k: r.get(k) for k in ("fine", "coarse", "sample3")}
    coarse = max(stats, key=lambda s: stats[s][0])
    rest = [s for s in stats if s != coarse]
    s3 = max(rest, key=lambda s: stats[s][1])
    fine = min((s for s in rest if s != s3), key=lambda s: stats[s][0])
    return {"fine": fine, "coarse": coarse, "sample3": s3}


def build_checks(data, facts):
    role = roles(data)
    fine, coarse, s3 = role["fine"], role["coarse"], role["sample3"]
    peak = data.series("peak_shear_stress_kPa")
    dy = data.series("final_vertical_disp_mm")
    zf = data.series("coordination_final")
    zdrop = data.series(lambda s, m: None if data.get(s, m, "coordination_initial") is None
                        else data.get(s, m, "coordination_initial") -
                        data.get(s, m, "coordination_final"))
    soft = data.series(lambda s, m: None if not data.get(s, m, "peak_shear_stress_kPa") else
                       1 - data.get(s, m, "residual_shear_stress_kPa") /
                       data.get(s, m, "peak_shear_stress_kPa"))
    band = data.series("porosity_shear_band")
    band_change = data.series(
        lambda s, m: None if data.get(s, m, "consolidated.porosity_shear_band") is None else
        data.get(s, m, "porosity_shear_band") - data.get(s, m, "consolidated.porosity_shear_band"))
    def out_change(s, m):
        before = data.get(s, m, "consolidated.porosity_outside_band")
        return None if before is None else data.get(s, m, "porosity_outside_band") - before
    fab = data.series("fabric_100_160")
    fab0 = data.series("consolidated.fabric.fraction_100_160")
    aniso = data.series("fabric_anisotropy")
    chain = {k: data.series(lambda s, m, k=k: (data.chains(s, m) or {}).get(k))
             for k in ("strong_band_ratio", "strong_left_right", "force_anisotropy")}
    steps = [abs(x) for v in peak.values() for x in np.diff(v) if np.isfinite(x)]
    median_step = float(np.median(steps)) if steps else None
    c = {}

    c["C1.1"] = trend_check(data, "C1.1", "The peak shear stress grows with mu_r", peak, +1,
                            "the peak shear stress")
    c["C1.1"].reason = sentences(facts.scatter(c["C1.1"].largest_reversal), facts.small())
    c["C1.2"] = gains_check(data, "C1.2", "Each further step of mu_r adds less peak stress",
                            peak)
    c["C1.2"].reason = sentences(
        "the steps are differences of two noisy peaks", facts.scatter(),
        f"the median step between neighbouring mu_r is {median_step:.1f} kPa" if median_step
        else "")
    c["C1.3"] = trend_check(data, "C1.3", "Post-peak softening is stronger at larger mu_r",
                            soft, +1, "the softening index 1 - residual / peak (residual: mean "
                            "shear stress over the last 10 % of the displacement)", 3)
    c["C1.3"].reason = sentences(
        "in a test this short the residual window (the last 10 % of the displacement) lies "
        "close to the peak", facts.short(), facts.scatter())

    c["C2.1"] = trend_check(data, "C2.1", "Dilation grows with mu_r", dy, +1,
                            "the vertical displacement at the end of shear")
    c["C2.1"].reason = sentences(facts.short(), facts.small())
    c["C2.2"] = trend_check(data, "C2.2", "The coordination number after shearing falls with "
                            "mu_r", zf, -1, "the coordination number Z at the end of shear")
    c["C2.2"].reason = sentences(facts.z_scatter(c["C2.2"].largest_reversal), facts.small())
    zi = data.series("coordination_initial")
    c["C2.3"] = trend_check(data, "C2.3", "The fall of the coordination number during shear is "
                            "larger at larger mu_r", zdrop, +1,
                            "the drop Z(consolidated) - Z(final)", 3)
    c["C2.3"].reason = sentences(
        "Z after consolidation already falls with mu_r (" +
        "; ".join(f"{label(s)} {fmt(zi[s][0], 3)} -> {fmt(zi[s][-1], 3)}" for s in data.samples) +
        "), because each specimen is consolidated with its case's mu_r; the drop during shear is "
        "then a small difference of two fluctuating numbers", facts.small())
    c["C2.4"] = compare_check(data, "C2.4", "Coarse sand is stronger than fine sand", peak,
                              [(coarse, ">", fine)], "peak shear stress, coarse > fine,")
    c["C2.4"].reason = sentences(facts.small())
    c["C2.5"] = compare_check(data, "C2.5", "Coarse sand dilates more than fine sand", dy,
                              [(coarse, ">", fine)], "vertical displacement after shear, coarse > "
                              "fine,")
    c["C2.5"].reason = sentences(facts.small(), facts.short())
    c["C2.6"] = compare_check(data, "C2.6", "Sample 3 (widest gradation, Dmax/Dmin 7.5) is the "
                              "weakest", peak, [(s3, "<", fine), (s3, "<", coarse)],
                              "peak shear stress, sample 3 < fine and sample 3 < coarse,")
    c["C2.7"] = compare_check(data, "C2.7", "Sample 3 is the least dilatant", dy,
                              [(s3, "<", fine), (s3, "<", coarse)],
                              "vertical displacement after shear, sample 3 < fine and sample 3 < "
                              "coarse,")
    for k in ("C2.6", "C2.7"):
        c[k].reason = sentences(facts.density(), facts.small())

    c["C3.1"] = trend_check(data, "C3.1", "The strong force chains gather at the shear band as "
                            "mu_r grows", chain["strong_band_ratio"], +1,
                            "the share of strong contacts (normal force above the mean) whose "
                            "contact point lies in the shear band, divided by the share of all "
                            "contacts there (1 = no preference; final.h5),", 3)
    c["C3.1"].reason = sentences(
        f"the band (2 x shear_band_half_width = {band_width(data)}) is a few grains wide and "
        "holds few strong contacts", facts.small())
    c["C3.2"] = trend_check(data, "C3.2", "The force chains are denser on the left than on the "
                            "right, more so at larger mu_r", chain["strong_left_right"], +1,
                            "the number of strong contacts in the left half of the measured "
                            "region over that in the right half (final.h5)", 3)
    c["C3.2"].reason = sentences(
        "the paper does not define 'left dense, right sparse'; this count is one reading of it",
        "each half holds a few dozen to a few hundred strong contacts", facts.small())
    c["C3.3"] = trend_check(data, "C3.3", "The force chain network is more anisotropic at larger "
                            "mu_r", chain["force_anisotropy"], +1,
                            "the anisotropy 2 (phi1 - phi2) of the normal-force-weighted fabric "
                            "tensor (final.h5)", 3)
    c["C3.3"].reason = sentences(facts.small())
    c["C3.4"] = trend_check(data, "C3.4", "The share of contact normals in [100, 160) deg falls "
                            "with mu_r", fab, -1, "fabric_100_160 after shear", 3)
    c["C3.4"].reason = fabric_reason(data, fab, fab0)
    c["C3.5"] = trend_check(data, "C3.5", "The fabric rose becomes flatter (more anisotropic) "
                            "with mu_r", aniso, +1, "the contact fabric anisotropy "
                            "a = 2 (phi1 - phi2) after shear", 3)
    c["C3.5"].reason = sentences(facts.small())
    c["C3.6"] = trend_check(data, "C3.6", "The porosity of the shear band grows with mu_r", band,
                            +1, "porosity_shear_band after shear", 4)
    c["C3.6"].reason = sentences(f"the band is {band_width(data)} wide, a few grains",
                                 facts.small())
    c["C3.7"] = pairwise_case_check(
        data, "C3.7", "Shearing opens the shear band more than the rest of the specimen",
        lambda s, m: finite_or_none(band_change[s][data.mus.index(m)]), out_change,
        "per case, the porosity change during shear inside the band (first number) exceeds the "
        "change outside it (second number)")
    c["C3.7"].reason = sentences("the measured region outside the band lies next to the walls "
                                 "and the platen", facts.small())

    c["A.1"] = compare_check(data, "A.1", "Coarse sand has a larger porosity in the middle of the "
                             "specimen than fine sand", band, [(coarse, ">", fine)],
                             "porosity_shear_band after shear, coarse > fine,", 4)
    c["A.2"] = compare_check(data, "A.2", "Shearing raises the porosity in the middle of coarse "
                             "sand more than in fine sand", band_change, [(coarse, ">", fine)],
                             "the increase of porosity_shear_band during shear, coarse > fine,", 4)
    for k in ("A.1", "A.2"):
        c[k].reason = sentences(
            f"a band {band_width(data)} wide holds only about {band_grains(data, coarse)} coarse "
            "grains across, so the packing next to the extension walls dominates its porosity",
            facts.small())
    return c


def finite_or_none(x):
    return float(x) if np.isfinite(x) else None


def band_width(data):
    w = data.config.get("output", {}).get("shear_band_half_width")
    return f"{2e3 * w:.2g} mm" if w else "?"


def band_grains(data, coarse):
    w = data.config.get("output", {}).get("shear_band_half_width")
    d = next((data.get(coarse, m, "specimen.d50_mm") for m in data.mus
              if data.get(coarse, m, "specimen.d50_mm")), None) if coarse else None
    return f"{2e3 * w / d:.1f}" if w and d else "a few"


def fabric_reason(data, fab, fab0):
    rise = [(s, m) for s in data.samples for i, m in enumerate(data.mus)
            if np.isfinite(fab[s][i]) and np.isfinite(fab0[s][i]) and fab[s][i] > fab0[s][i]]
    principal = [data.get(s, m, "stages.final.fabric.principal_deg") for (s, m) in data.grid]
    principal = [p for p in principal if p is not None]
    txt = ("with the upper box moving in +x, [100, 160) deg holds the direction of major "
           "compression of the shear (135 deg), so shearing fills it: the share grows from "
           f"consolidation to the end of shear in {len(rise)} of {len(data.grid)} cases")
    if principal:
        txt += (f", and the principal fabric direction after shear is {min(principal):.0f} to "
                f"{max(principal):.0f} deg")
    mirror = mirror_sector_trend(data)
    return sentences(txt, "a stronger rolling resistance makes the fabric more anisotropic "
                     "(C3.5) around this direction, which raises the share rather than lowering "
                     "it", "the paper may measure its angles clockwise (or shear the other way): "
                     "[100, 160) deg clockwise is [20, 80) deg here, the sector of the minor "
                     "principal direction" + (f"; its share after shear is {mirror}" if mirror
                                              else ""))


def mirror_sector_trend(data):
    """The share of contact normals in [20, 80) deg (rose_10deg of summary.json) by sample."""
    parts, down = [], 0
    for s in data.samples:
        v = []
        for m in data.mus:
            s_ = data.summary(s, m)
            rose = (((s_ or {}).get("stages") or {}).get("final") or {}).get("fabric", {}).get(
                "rose_10deg")
            v.append(sum(rose[2:8]) if rose and len(rose) == 18 else np.nan)
        v = np.array(v)
        ok = np.isfinite(v)
        if ok.sum() < 2:
            continue
        falls = v[ok][-1] < v[ok][0] and spearman(np.array(data.mus)[ok], v[ok]) < 0
        down += falls
        parts.append(f"{label(s)} " + ", ".join(fmt(x, 3) for x in v))
    if not parts:
        return ""
    return (" / ".join(parts) + f" over mu_r {', '.join(f'{m:g}' for m in data.mus)}, falling "
            f"overall for {down} of {len(parts)} samples")


# --- report sections -----------------------------------------------------------------------------


def load_paper(path):
    """Reference setup of the paper: the values of its text, updated from a paper study file."""
    paper = {"setup": dict(PAPER_SETUP), "particles": dict(PAPER_PARTICLES), "mu": PAPER_MU,
             "file": None}
    if path and Path(path).is_file():
        study = read_json(path) or {}
        paper["file"] = str(path)
        paper["setup"].update({k: v for k, v in flatten(study.get("base", {})).items()
                               if isinstance(v, (int, float))})
        for dim in study.get("matrix", []):
            if dim.get("parameter") == "rolling_friction":
                paper["mu"] = [float(v) for v in dim.get("values", [])]
        for name, entry in study.get("samples", {}).items():
            lib = read_json(Path(path).parent / entry.get("library", "")) or {}
            info = lib.get("samples", {}).get(entry.get("name", name), {}).get("paper", {})
            if "particles" in info:
                paper["particles"][name] = int(info["particles"])
    return paper


def section_setup(data, paper):
    cfg = flatten(data.config) if data.config else {}
    varied = {"rolling_friction": "contact.ball_ball.rolling_friction", "sample": "sample.name"}
    rows = []
    for k, v in cfg.items():
        if k in ("name", "sample.gradation_mm") or isinstance(v, list):
            continue
        shown = "varies (matrix)" if k in varied.values() else fmt(v)
        p = paper["setup"].get(k)
        rows.append([f"`{k}`", shown, "-" if p is None else fmt(p),
                     "" if p is None or shown.startswith("varies") or
                     np.isclose(float(v), float(p)) else "differs"])
    desc = (data.study_file or {}).get("description", "")
    out = ["## Setup", "",
           f"Study `{data.name}` ({data.meta.get('file', 'study file unknown')}): "
           f"{len(data.grid)} cases, samples {', '.join(data.samples)} x mu_r "
           f"{', '.join(f'{m:g}' for m in data.mus)}." + (f" {desc}" if desc else ""), ""]
    if data.other_params:
        out += [f"The study has further parameters ({', '.join(data.other_params)}); this report "
                f"uses the cases at {data.fixed_other}.", ""]
    missing = [f"{s} mu_r {m:g}" for s in data.samples for m in data.mus
               if not data.summary(s, m)]
    if missing:
        out += [f"Cases without summary.json (left out): {', '.join(missing)}.", ""]
    out += ["### Parameters", "",
            "From `config.resolved.json` of case `" + (data.done[0] if data.done else "?") +
            "` (SI units); the paper's values are those of its Table 1 and protocol" +
            (f", updated from {paper['file']}" if paper["file"] else "") + ".", "",
            md_table(["key", "this study", "paper", ""], rows) if rows else
            "No config.resolved.json found.", ""]
    srows = []
    for s in data.samples:
        def get(k, s=s):
            return [v for m in data.mus if (v := data.get(s, m, k)) is not None]

        def first(k):
            return (get(k) or [None])[0]
        nc = get("porosity_consolidated")
        conv = [data.get(s, m, "stages.consolidate.converged") for m in data.mus]
        conv = [c for c in conv if c is not None]
        n, p = first("particles"), paper["particles"].get(s)
        srows.append([label(s), fmt(int(n)) if n else "-", fmt(p) if p else "-",
                      fmt(first("specimen.expected_count"), 5),
                      f"{fmt(first('specimen.d_min_mm'), 3)}-{fmt(first('specimen.d_max_mm'), 3)}",
                      fmt(first("specimen.d50_mm"), 3), fmt(first("specimen.cu"), 3),
                      fmt(first("porosity_generated"), 4),
                      f"{min(nc):.4f}-{max(nc):.4f}" if nc else "-",
                      fmt(first("timestep_s"), 4),
                      f"{int(sum(conv))}/{len(conv)}" if conv else "-"])
    out += ["### Specimens", "",
            "From each case's `summary.json`: N disks (the paper's Table 2 count beside it), the "
            "generated gradation, the porosity after generation and after consolidation (range "
            "over mu_r: each case consolidates with its own mu_r), the time step and the "
            "consolidations that converged.", "",
            md_table(["sample", "N", "N paper", "N expected", "D [mm]", "d50 [mm]", "Cu",
                      "porosity generated", "porosity consolidated", "dt [s]", "converged"],
                     srows), ""]
    diffs = [f"`{r[0].strip('`')}`: {r[1]} here, {r[2]} in the paper" for r in rows
             if r[3] == "differs"]
    out += ["### Differences from the paper's setup", "",
            ("The parameters that differ from the paper's: " + "; ".join(diffs) + "."
             if diffs else "None of the listed parameters differs from the paper's."),
            "Rolling coefficients: " + ", ".join(f"{m:g}" for m in data.mus) + " here, " +
            ", ".join(f"{m:g}" for m in paper["mu"]) + " in the paper.", ""]
    return "\n".join(out)


def cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return "unknown"


def section_runtime(data):
    walls = {cid: t["wall_seconds"] for cid, t in data.timing.items() if t}
    threads = sorted({t.get("threads") for t in data.timing.values() if t})
    psteps = sum(t.get("particle_steps", 0) for t in data.timing.values() if t)
    starts = [s["started"] for s in data.status.values() if s and "started" in s]
    ends = [s["updated"] for s in data.status.values() if s and "updated" in s]
    out = ["## Run time and machine", ""]
    if walls:
        worst = max(walls, key=walls.get)
        out += [md_table(["measure", "value"], [
            ["cases timed (timing.json)", f"{len(walls)} of {len(data.grid)}"],
            ["sum of wall_seconds", f"{sum(walls.values()):.1f} s"],
            ["largest wall_seconds", f"{walls[worst]:.1f} s ({worst})"],
            ["mean wall_seconds", f"{np.mean(list(walls.values())):.1f} s"],
            ["threads per case", ", ".join(str(t) for t in threads)],
            ["particle-steps, all cases", f"{psteps:.3g}"],
            ["elapsed, first start to last finish (status.json; includes any gaps between "
             "sessions)", f"{max(ends) - min(starts):.1f} s" if starts and ends else "-"],
        ]), ""]
    else:
        out += ["No timing.json found: the run times are unknown.", ""]
    try:
        ncpu = len(os.sched_getaffinity(0))
    except AttributeError:
        ncpu = os.cpu_count()
    prov = data.provenance
    out += [f"Machine: {cpu_model()}, {ncpu} cores (nproc) on the machine that wrote this report; "
            f"the cases ran on host `{prov.get('host', '?')}` with {prov.get('program', 'dem')} "
            f"{prov.get('version', '?')}.", ""]
    # Builds: provenance.json names the build of a case's last session; a case resumed with
    # another build says so only through its session count.
    builds = {}
    for cid, pv in sorted(data.provenances.items()):
        builds.setdefault(pv.get("commit", "?"), []).append(
            f"{cid}" + (f" ({pv.get('sessions')} sessions)" if pv.get("sessions", 1) != 1 else ""))
    if builds:
        out += ["Builds (commit of the last session of each case; a `-dirty` commit had "
                "uncommitted changes when it was built):", ""]
        out += [md_table(["commit", "cases"], [[k, ", ".join(v)] for k, v in builds.items()]), ""]
        if len(builds) > 1:
            out += ["The cases did not all run on one build. Builds differ in how force sums are "
                    "grouped, not in the physics; through the chaotic dynamics of a granular "
                    "packing a last-digit difference grows into a different realisation of the "
                    "same test. How far apart two realisations land is measured only by repeat "
                    "runs (`--repeat`, next section if given).", ""]
        out += build_speed(data, ncpu)
    return "\n".join(out)


def build_speed(data, ncpu):
    """Wall time per particle-step of each build, from the cases run in one session on it, and
    what the whole matrix would take at the fastest build's rate."""
    rates = {}
    for cid, t in data.timing.items():
        pv = data.provenances.get(cid, {})
        if not t or t.get("sessions", 1) != 1 or not t.get("wall_seconds"):
            continue
        rates.setdefault(pv.get("commit", "?"), []).append(
            (cid, 1e9 * t["wall_seconds"] / t["particle_steps"]))
    if not rates:
        return []
    rows = []
    for commit, v in sorted(rates.items(), key=lambda kv: np.median([r for _, r in kv[1]])):
        rows.append([commit, f"{np.median([r for _, r in v]):.1f}",
                     f"{min(r for _, r in v):.1f}-{max(r for _, r in v):.1f}",
                     ", ".join(c for c, _ in sorted(v))])
    out = ["Speed of each build in these runs (wall time per particle-step of the cases run in one "
           "session; each case on one thread, cases side by side, so the host's load is "
           "included):", "",
           md_table(["commit", "median [ns]", "range [ns]", "cases"], rows), ""]
    best = min(rates, key=lambda c: np.median([r for _, r in rates[c]]))
    ns = np.median([r for _, r in rates[best]])
    psteps = sum(t.get("particle_steps", 0) for t in data.timing.values() if t)
    jobs = max(1, ncpu or 1)
    est = psteps * ns * 1e-9 / jobs
    out += [f"At the rate of build {best} ({ns:.1f} ns per particle-step) the {len(data.timing)} "
            f"cases ({psteps:.3g} particle-steps) would take about {est / 3600:.1f} h with {jobs} "
            "cases at a time (an estimate from the rate, not a run; the largest cases, whose "
            "contact counts differ, may not run at the same rate).", ""]
    return out


REPEAT_KEYS = [("peak_shear_stress_kPa", "peak tau [kPa]"),
               ("final_vertical_disp_mm", "final dy [mm]"),
               ("coordination_final", "Z final"),
               ("porosity_consolidated", "porosity consolidated")]


def section_repeats(data, repeat_dirs):
    """Cases run again (another build or session) in other results folders, side by side."""
    rows, diffs = [], {k: [] for k, _ in REPEAT_KEYS}
    for rdir in repeat_dirs:
        for cid in sorted(data.done):
            rs = read_json(Path(rdir) / cid / "summary.json")
            if not rs:
                continue
            s = data.case_summary[cid]
            b0 = data.provenances.get(cid, {}).get("commit", "?")
            b1 = (read_json(Path(rdir) / cid / "provenance.json") or {}).get("commit", "?")
            row = [cid, f"{b0} / {b1}"]
            for k, _ in REPEAT_KEYS:
                a, b = s.get(k), rs.get(k)
                if a is None or b is None:
                    row.append("-")
                    continue
                rel = (b - a) / abs(a) if a else float("nan")
                diffs[k].append(rel)
                row.append(f"{fmt(a)} / {fmt(b)} ({100 * rel:+.1f} %)")
            rows.append(row)
    out = ["## Repeat runs", ""]
    if not rows:
        return "\n".join(out + ["No case of this study was found in the repeat folders "
                                 f"({', '.join(str(d) for d in repeat_dirs)}).", ""])
    out += [f"Cases run a second time into {', '.join(f'`{d}`' for d in repeat_dirs)} (same "
            "study file, each specimen generated anew by the same procedure; build of the batch "
            "/ of the repeat). The "
            "differences are those between two realisations of the same test, and set the "
            "resolution of the comparisons below: a difference between two cases smaller than "
            "these says nothing.", "",
            md_table(["case", "builds"] + [f"{label} batch / repeat" for _, label in REPEAT_KEYS],
                     rows), ""]
    peak = [abs(v) for v in diffs["peak_shear_stress_kPa"]]
    dy = [abs(v) for v in diffs["final_vertical_disp_mm"]]
    if peak:
        out += [f"Largest difference over {len(peak)} repeated case(s): peak shear stress "
                f"{100 * max(peak):.1f} % (median {100 * float(np.median(peak)):.1f} %), final "
                f"vertical displacement {100 * max(dy):.1f} % (median "
                f"{100 * float(np.median(dy)):.1f} %)." if dy else "", ""]
    return "\n".join(out)


def section_tables(data):
    out = ["## Tables", "",
           "The collected results of `dem study collect`, rounded to 4 significant digits.", ""]
    out += ["### summary.csv", ""]
    if data.summary_csv is not None:
        df = data.summary_csv
        out += [md_table(list(df.columns), df.itertuples(index=False, name=None)), ""]
    else:
        out += ["summary.csv is missing: run `dem study collect`.", ""]
    pivots = sorted(data.results.glob("pivot_*.csv"))
    for p in pivots:
        try:
            df = pd.read_csv(p)
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
            continue
        header = ["sample \\ mu_r"] + list(df.columns[1:])
        out += [f"### {p.stem.replace('pivot_', '')} ({p.name})", "",
                md_table(header, df.itertuples(index=False, name=None)), ""]
    if not pivots:
        out += ["### Pivot tables", "", "No pivot_*.csv found: run `dem study collect`.", ""]
    return "\n".join(out)


def section_figures(data, figures_dir, report_dir):
    out = ["## Figures", "",
           f"Made by `scripts/figures.py` in `{figures_dir}` (each also as PDF).", ""]
    found = 0
    for stem, caption in FIGURES:
        png = figures_dir / f"{stem}.png"
        rel = os.path.relpath(png, report_dir)
        if png.is_file():
            found += 1
            out += [f"**{caption}** ([PDF]({rel[:-4]}.pdf))", "", f"![{caption}]({rel})", ""]
        else:
            out += [f"**{caption}**: not found ({rel}); run `scripts/figures.py {data.results}`.",
                    ""]
    out.insert(3, f"{found} of {len(FIGURES)} figures found.\n")
    return "\n".join(out)


SECTIONS = [
    ("Abstract", "Increasing the rolling resistance mu_r raises the peak shear stress, the "
     "dilation and the porosity in the middle of the specimen, and lowers the coordination number "
     "more and more; fewer contact normals point in [100, 160) deg, the fabric rose flattens and "
     "the force chains become more anisotropic. Coarse sand is stronger, more dilatant and looser "
     "in the middle than fine sand; the widest gradation (sample 3) is weaker and less dilatant.",
     ["C1.1", "C2.1", "C3.6", "C2.2", "C2.3", "C3.4", "C3.5", "C3.3", "C2.4", "C2.5", "A.1",
      "A.2", "C2.6", "C2.7"], ["A.1", "A.2"]),
    ("Conclusion 1: rolling resistance and shear strength", "More rolling resistance means a "
     "higher shear strength, but each increment of mu_r adds less, and the softening after the "
     "peak becomes more marked.", ["C1.1", "C1.2", "C1.3"], ["C1.1", "C1.2", "C1.3"]),
    ("Conclusion 2: dilatancy, coordination and the samples", "More rolling resistance gives more "
     "dilation and a stronger fall of the coordination number. Coarse sand is stronger and more "
     "dilatant than fine sand; a wider size range (larger Dmax/Dmin) weakens both strength and "
     "dilation.", ["C2.1", "C2.2", "C2.3", "C2.4", "C2.5", "C2.6", "C2.7"],
     ["C2.1", "C2.2", "C2.3", "C2.4", "C2.5", "C2.6", "C2.7"]),
    ("Conclusion 3: force chains, fabric and porosity", "With more rolling resistance the strong "
     "force chains move towards the shear band, they are denser on the left than on the right, "
     "the network is more anisotropic, the share of contacts in [100, 160) deg falls, the fabric "
     "flattens, and the porosity of the shear band rises clearly.",
     ["C3.1", "C3.2", "C3.3", "C3.4", "C3.5", "C3.6", "C3.7"],
     ["C3.1", "C3.2", "C3.3", "C3.4", "C3.5", "C3.6", "C3.7"]),
]


def section_conclusions(checks):
    out = ["## The paper's conclusions against the data", "",
           "Each section paraphrases a part of the paper, lists its claims with the rule used and "
           "the numbers, and gives a verdict (the section's verdict combines its claims: all "
           "reproduced, none, or some). mu_r is the ball-ball rolling coefficient.", "",
           "### Verdicts at a glance", "",
           md_table(["claim", "", "verdict", "numbers"],
                    [[c.cid, c.claim, c.verdict, c.key_numbers] for c in checks.values()]), ""]
    for title, paraphrase, ids, home in SECTIONS:
        verdict = combine(checks[i].verdict for i in ids)
        parts = ", ".join(f"{i} {checks[i].verdict}" for i in ids)
        out += [f"### {title}", "", f"The paper: {paraphrase}", "",
                f"**Section verdict: {verdict}** ({parts}).", ""]
        shown = [i for i in ids if i not in home]
        if shown:
            where = {i: t.split(":")[0] for t, _, _, h in SECTIONS for i in h}
            out += ["Claims of this part tested in detail in another section:", "",
                    md_table(["claim", "", "verdict", "numbers", "details"],
                             [[i, checks[i].claim, checks[i].verdict, checks[i].key_numbers,
                               where.get(i, "-")] for i in shown]), ""]
        out += [checks[i].markdown() for i in ids if i in home]
    return "\n".join(out)


def section_notes(data, facts):
    notes = []
    first = []
    for (s, m), cid in sorted(data.grid.items()):
        ts = data.timeseries(s, m)
        if ts is not None and len(ts):
            first.append((ts.shear_stress_kPa.iloc[0], cid))
    if first:
        lo = min(first)
        notes.append(f"The shear stress at u = 0 (the consolidated state) ranges from "
                     f"{min(first)[0]:.1f} to {max(first)[0]:.1f} kPa (lowest: {lo[1]}): the "
                     "specimen pushes unevenly on the upper side walls before shearing.")
    contr = [c for (s, m), c in data.grid.items()
             if (data.get(s, m, "largest_contraction_mm") or 0) > 0]
    notes.append(f"Initial contraction (the paper: every specimen contracts before it dilates) "
                 f"appears in {len(contr)} of {len(data.grid)} cases"
                 + (f" ({', '.join(sorted(contr))})" if contr else "") + ".")
    rising = 0
    for (s, m) in data.grid:
        ts = data.timeseries(s, m)
        if ts is not None and len(ts) > 5:
            u, v = ts.shear_disp_mm.to_numpy(), ts.vertical_disp_mm.to_numpy()
            tail = u >= 0.8 * u.max()
            slope_end = np.polyfit(u[tail], v[tail], 1)[0]
            slope_all = v[-1] / u[-1] if u[-1] else 0
            rising += slope_end > 0.5 * slope_all > 0
    notes.append(f"The vertical displacement is still rising at the end of shear (slope over the "
                 f"last 20 % above half the mean slope) in {rising} of {len(data.grid)} cases: the "
                 "dilation has not levelled off as in the paper's Fig. 7.")
    if facts.peak_at_end:
        notes.append(f"{len(facts.peak_at_end)} cases peak in the last 5 % of the displacement, "
                     "so their peak may not be reached: " + ", ".join(
                         data.grid[k] for k in sorted(facts.peak_at_end)) + ".")
    zup = [data.grid[(s, m)] for (s, m) in data.grid
           if (data.get(s, m, "coordination_final") or 0) >
           (data.get(s, m, "coordination_initial") or 1e9)]
    if zup:
        notes.append(f"Z increases during shear in {', '.join(sorted(zup))} (the paper: Z falls "
                     "during shear).")
    err = [(data.get(s, m, "normal_stress_mean_error"), data.grid[(s, m)]) for (s, m) in data.grid
           if data.get(s, m, "normal_stress_mean_error") is not None]
    high = sorted(c for e, c in err if abs(e) > 0.01)
    if err:
        notes.append(f"Mean normal stress error during shear: {min(e for e, _ in err):+.4f} to "
                     f"{max(e for e, _ in err):+.4f}; above the 1 % the protocol asks in "
                     f"{len(high)} cases" + (f" ({', '.join(high)})" if high else "") + ".")
    inert = [(data.get(s, m, "inertial_number"), s) for (s, m) in data.grid
             if data.get(s, m, "inertial_number") is not None]
    over = sorted({s for i, s in inert if i > 1e-3})
    if inert:
        notes.append(f"Inertial number {min(i for i, _ in inert):.2g} to "
                     f"{max(i for i, _ in inert):.2g}; above 1e-3 (not quasi-static) for "
                     + (", ".join(over) if over else "no sample") + ".")
    unconv = [data.grid[k] for k in data.grid
              if data.get(*k, "stages.consolidate.converged") == 0.0]
    notes.append("Consolidation converged in every case." if not unconv else
                 f"Consolidation did not converge in: {', '.join(sorted(unconv))}.")
    cells = data.config.get("output", {})
    box = data.config.get("box", {})
    if cells.get("map_nx") and box.get("length"):
        cell = 1e3 * box["length"] / cells["map_nx"]
        d50 = max((v for v in facts.d50.values() if v), default=None)
        if d50:
            notes.append(f"The porosity map cells are {cell:.2g} mm wide, against d50 up to "
                         f"{d50:.2g} mm: single cells are grain-scale noise (Fig. 13 shows "
                         "3 x 3-cell windows).")
    return "\n".join(["## Notes on the data", "",
                      "Things in the data worth knowing before reading the verdicts.", ""] +
                     [f"- {n}" for n in notes] + [""])


def write_report(data, paper, figures_dir, out_path, repeat_dirs=()):
    facts = Facts(data, paper)
    checks = build_checks(data, facts)
    now = datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC")
    overall = combine(c.verdict for c in checks.values())
    counts = {v: sum(c.verdict == v for c in checks.values())
              for v in (REPRODUCED, PARTLY, NOT, NOT_EVALUATED)}
    head = [f"# Reproduction report: study `{data.name}`", "",
            f"Generated by `scripts/report.py` on {now} from `{data.results}`. It compares the "
            "results with *DEM modeling direct shearing behavior of sand considering anti-rotation "
            f"of particle* (PFC2D, 150 kPa). Overall: {overall}; of {len(checks)} claims, " +
            ", ".join(f"{n} {v}" for v, n in counts.items() if n) + ".", ""]
    parts = [section_setup(data, paper), section_runtime(data)]
    if repeat_dirs:
        parts.append(section_repeats(data, repeat_dirs))
    parts += [section_tables(data),
             section_figures(data, figures_dir, out_path.parent), section_conclusions(checks),
             section_notes(data, facts)]
    out_path.write_text("\n".join(head + parts).rstrip() + "\n")
    return checks


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="study results folder (with study.json)")
    ap.add_argument("--paper-study-file", default=str(REPO / "studies" / "paper.json"),
                    help="the study file of the full paper study (default studies/paper.json)")
    ap.add_argument("--out", help="report file (default RESULTS_DIR/REPORT.md)")
    ap.add_argument("--figures", help="figures folder (default RESULTS_DIR/figures)")
    ap.add_argument("--repeat", action="append", default=[], metavar="DIR",
                    help="a results folder holding some of the same cases run again (another "
                         "build or session); the report compares them (may be repeated)")
    args = ap.parse_args(argv)
    for d in args.repeat:
        if not Path(d).is_dir():
            raise SystemExit(f"error: --repeat {d}: no such folder")
    data = StudyData(args.results)
    out = Path(args.out) if args.out else data.results / "REPORT.md"
    figures = Path(args.figures) if args.figures else data.results / "figures"
    out.parent.mkdir(parents=True, exist_ok=True)
    checks = write_report(data, load_paper(args.paper_study_file), figures.resolve(),
                          out.resolve(), args.repeat)
    for c in checks.values():
        print(f"{c.cid:5s} {c.verdict:18s} {c.claim}")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
