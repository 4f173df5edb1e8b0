#!/usr/bin/python3
"""The paper's claims under each reading of its preparation (docs/densities.md, issue 30): the
same tests as REPORT.md's (scripts/paper_claims.py) on the cases of each reading, side by side.

A reading is a label and the cases that make it, from one or more results folders (a study's, or
a committed folder with summary.csv only), each optionally restricted to some dimension values
and, for a folder without a `sample` dimension, given its sample:

    --reading "a=results/paper+results/quasistatic/density-sample3#sample3"
    --reading "c=results/readings-dr@preparation.target_relative_density=0.85"

(`+` joins folders, `#SAMPLE` names a folder's sample, `@param=value` keeps the cases at that
value, `@param=v1|v2` at either; several `@` conditions may follow each other). `--mu 0,0.4` keeps those rolling
coefficients only, so that every reading is tested on the same grid. The limit void ratios of each
sample (`--limits fine=results/densities/fine`, a `dem densities` table or its folder) give every
case its relative density at the start of shear, Dr = (e_max - e) / (e_max - e_min), from its
porosity after confinement (summary.csv's relative_density_consolidated where the case has it).

Writes (--out DIR): readings.md (the state of the specimens per reading and sample; the claims x
readings verdict table; each claim's numbers per reading; the coordination number at mu_r = 0
during shear, total and mechanical, with paired intervals) and readings.csv (a row per reading
and claim: verdict and numbers), and each reading's merged cases (DIR/<label>/summary.csv).

With --paper-report (the paper study's REPORT.md) the report gains a section, between markers
(replaced when run again), that lists each claim it finds contradicted with its verdict under
each reading.

Usage: /usr/bin/python3 scripts/readings.py --reading L=SPEC [--reading ...] --limits S=DIR ...
           [--mu 0,0.4] [--paper-study studies/paper.json] [--paper-report REPORT.md] --out DIR
Exit code 2 on bad input (a folder that is not a results folder, a reading without cases, a
limits table that cannot be read).
"""
import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from check_python import require  # noqa: E402 (the packages, before they are imported)

require('numpy', 'pandas', 'scipy')

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import paper_claims as claims  # noqa: E402
import results as R  # noqa: E402
from report_text import fmt, md_table  # noqa: E402

# The state of the specimens at the start of shear (mean [95 % interval] per reading and sample).
STATE = [("porosity_consolidated", "porosity", 4), ("relative_density_consolidated", "Dr", 3),
         ("coordination_initial", "Z", 3), ("coordination_mech_initial", "Z mech", 3),
         ("target_friction", "friction f", 3)]
VERDICT_SHORT = {claims.REPRODUCED: "reproduced", claims.PARTLY: "partly",
                 claims.CONTRADICTED: "contradicted", claims.NOT_RESOLVED: "not resolved",
                 claims.NOT_EVALUATED: "not evaluated"}


class InputError(Exception):
    pass


def parse_source(text):
    """'DIR#SAMPLE@p=v@q=w' -> (dir, sample or None, {p: v})."""
    head, *conds = text.split("@")
    path, _, sample = head.partition("#")
    where = {}
    for c in conds:
        p, eq, v = c.partition("=")
        if not eq or not p or not v:
            raise InputError(f"{text}: expected @param=value, got @{c}")
        where[p] = [number_or_text(x) for x in v.split("|")]
    return Path(path), sample or None, where


def number_or_text(v):
    try:
        return float(v)
    except ValueError:
        return v


def matches(case, where):
    """Whether a case (a row of Results.cases) has one of the values of every condition."""
    for p, values in where.items():
        v = case.get(p)
        if not any(v == x or (isinstance(x, float) and isinstance(v, (int, float)) and
                              abs(float(v) - x) < 1e-12) for x in values):
            return False
    return True


def parse_reading(text):
    label, eq, spec = text.partition("=")
    if not eq or not label or not spec:
        raise InputError(f"--reading {text}: expected LABEL=DIR[#SAMPLE][@param=value][+DIR...]")
    return label, [parse_source(s) for s in spec.split("+")]


def read_limits(text):
    """'fine=DIR' -> ('fine', e_min, e_max) from a `dem densities` table or its folder."""
    sample, eq, path = text.partition("=")
    if not eq:
        raise InputError(f"--limits {text}: expected SAMPLE=DIR")
    p = Path(path)
    if p.is_dir():
        p = p / "densities_summary.csv"
    t = R.read_csv(p)
    if t is None or "procedure" not in t.columns or "void_ratio_mean" not in t.columns:
        raise InputError(f"{p}: not a `dem densities` table (densities_summary.csv)")
    e = dict(zip(t.procedure, t.void_ratio_mean))
    if not (0 < e.get("densest", -1) < e.get("loosest", -1)):
        raise InputError(f"{p}: expected rows densest and loosest with 0 < e_min < e_max")
    return sample, float(e["densest"]), float(e["loosest"])


def relative_density(porosity, limits):
    e_min, e_max = limits
    e = porosity / (1.0 - porosity)
    return (e_max - e) / (e_max - e_min)


def merged_rows(sources, limits, mus, left_out=None):
    """The done cases of a reading as flat summary rows (sample, rolling_friction, replicate,
    seed, the numbers), each with its relative density at the start of shear. The questionable
    cases are left out (as REPORT.md's tests leave them out), their ids added to `left_out`."""
    rows = []
    for k, (path, sample, where) in enumerate(sources):
        try:
            res = R.Results(path)
        except R.ResultsError as e:
            raise InputError(str(e))
        has_sample = res.has("sample")
        if not has_sample and sample is None:
            raise InputError(f"{path}: no sample dimension; name its sample ({path}#SAMPLE)")
        for p in where:
            if not res.has(p):
                raise InputError(f"{path}: no dimension {p} (@{p}=...)")
        for _, c in res.cases.iterrows():
            if not matches(c, where):
                continue
            s = res.summary(c.case)
            if s is None:
                continue
            mu = float(c.rolling_friction)
            if mus is not None and not any(abs(mu - m) < 1e-12 for m in mus):
                continue
            if res.questionable(c.case):
                if left_out is not None:
                    left_out.append(c.case)
                continue
            name = c["sample"] if has_sample else sample
            row = {"case": f"s{k + 1}-{c.case}", "sample": name, "rolling_friction": mu,
                   "replicate": int(c.replicate), "seed": c.seed}
            row.update({key: v for key, v in s.items()
                        if isinstance(v, (int, float)) and not isinstance(v, bool)})
            if "relative_density_consolidated" not in row and name in limits:
                row["relative_density_consolidated"] = relative_density(
                    row["porosity_consolidated"], limits[name])
            rows.append(row)
    return rows


def write_reading(out, label, rows):
    """DIR/<label>/summary.csv, the columns of a committed results folder."""
    d = out / label
    d.mkdir(parents=True, exist_ok=True)
    df = pd.DataFrame(rows)
    first = ["case", "sample", "rolling_friction", "replicate", "seed"]
    df = df[first + sorted(c for c in df.columns if c not in first)]
    df.to_csv(d / "summary.csv", index=False)
    return d


def state_table(readings):
    """Per reading and sample: n and the state at the start of shear."""
    head = ["reading", "sample", "n"] + [t for _, t, _ in STATE]
    body = []
    for label, df in readings:
        for s in dict.fromkeys(df["sample"]):
            g = df[df["sample"] == s]
            cells = []
            for key, _, d in STATE:
                v = g[key].dropna().tolist() if key in g else []
                n, m, _, _, lo, hi = R.mean_interval(v)
                cells.append("-" if not n else fmt(m, d) if n < 2 else
                             f"{fmt(m, d)} [{fmt(lo, d)}, {fmt(hi, d)}]")
            body.append([label, s, str(len(g))] + cells)
    return md_table(head, body)


def coordination_rows(readings):
    """At mu_r = 0: the change of Z and of the mechanical Z over the shear, per case (final -
    initial), mean [95 % interval] per reading and sample."""
    body = []
    for label, df in readings:
        g0 = df[np.isclose(df["rolling_friction"], 0.0)]
        for s in dict.fromkeys(g0["sample"]):
            g = g0[g0["sample"] == s]
            cells = []
            for a, b in [("coordination_initial", "coordination_final"),
                         ("coordination_mech_initial", "coordination_mech_final")]:
                n, m, _, _, lo, hi = R.mean_interval((g[b] - g[a]).dropna().tolist())
                cells.append(f"{fmt(g[a].mean(), 3)} -> {fmt(g[b].mean(), 3)}: "
                             f"{claims.signed(m, 3)} [{claims.signed(lo, 3)}, "
                             f"{claims.signed(hi, 3)}]" if n > 1 else "-")
            dr = g["relative_density_consolidated"].mean() if "relative_density_consolidated" \
                in g else math.nan
            body.append([label, s, str(len(g)), fmt(dr, 2)] + cells)
    return md_table(["reading", "sample", "n", "Dr", "Z: initial -> final: change [95 %]",
                     "Z mech: initial -> final: change [95 %]"], body)


def judge_reading(path, paper):
    res = R.Results(path)
    checks, _ = claims.judge(res, paper, {})
    return {c.cid: c for _, c in checks}


def report(readings, checks, labels_text):
    ids = []
    for by_id in checks.values():
        ids += [c for c in by_id if c not in ids]
    table = []
    for cid in ids:
        claim = next(by_id[cid].claim for by_id in checks.values() if cid in by_id)
        table.append([cid, claim] + [VERDICT_SHORT.get(checks[r][cid].verdict, "-")
                                     if cid in checks[r] else "-" for r, _ in readings])
    counts = []
    for r, _ in readings:
        v = [c.verdict for c in checks[r].values()]
        counts.append(f"{r}: {v.count(claims.REPRODUCED)} reproduced, "
                      f"{v.count(claims.PARTLY)} partly, {v.count(claims.CONTRADICTED)} "
                      f"contradicted, {v.count(claims.NOT_RESOLVED)} not resolved, "
                      f"{v.count(claims.NOT_EVALUATED)} not evaluated")
    out = ["# The paper's claims under each reading of its preparation", "",
           "Written by scripts/readings.py (docs/densities.md). The readings:", "",
           labels_text, "",
           "## The specimens at the start of shear", "",
           "Mean [95 % interval] over the cases (every mu_r); Dr from the samples' limit void "
           "ratios (results/densities).", "", state_table(readings), "",
           "## Claims x readings", "",
           "Each claim tested as in REPORT.md (scripts/paper_claims.py: trends over mu_r paired "
           "by seed, samples compared by Welch's test, 95 % intervals), on each reading's cases.",
           "", md_table(["claim", "the paper says", *[r for r, _ in readings]], table), "",
           *[f"- {c}" for c in counts], "",
           "## The coordination number at mu_r = 0 during the shear", "",
           "Per case, final - initial (paired), mean [95 % interval]; Z counts every contact, Z "
           "mech leaves out the disks with fewer than two contacts (rattlers).", "",
           coordination_rows(readings), "",
           "## Each claim's numbers", ""]
    for cid in ids:
        out.append(f"### {cid}")
        out.append("")
        for r, _ in readings:
            if cid in checks[r]:
                c = checks[r][cid]
                out.append(f"- **{r}** ({VERDICT_SHORT.get(c.verdict, c.verdict)}): "
                           f"{c.key_numbers}")
        out.append("")
    return "\n".join(out)


MARK_BEGIN = "<!-- readings: written by scripts/readings.py --paper-report; do not edit -->"
MARK_END = "<!-- /readings -->"


def contradicted_claims(report_text):
    """[(claim id, claim)] of the rows of a REPORT.md's "Verdicts at a glance" table whose verdict
    is contradicted."""
    out, table = [], False
    for line in report_text.splitlines():
        if line.startswith("### Verdicts at a glance"):
            table = True
        elif table and line.startswith("#"):
            break
        elif table and line.startswith("| C") or table and line.startswith("| A."):
            cells = [c.strip() for c in line.strip("|").split("|")]
            if len(cells) >= 3 and cells[2] == claims.CONTRADICTED:
                out.append((cells[0], cells[1]))
    return out


def pointer_section(report_text, readings, checks, where):
    """The section for the paper's REPORT.md: each claim it finds contradicted, with its verdict
    and numbers under each reading."""
    lines = [MARK_BEGIN, "## The contradicted claims under other readings of the preparation", "",
             "The paper generates every sample at 15 % porosity and says no more about the state "
             "its specimens start shearing in. The claims this report finds contradicted, tested "
             f"again on specimens prepared to other states after confinement ({where}; "
             "docs/densities.md):", ""]
    found = contradicted_claims(report_text)
    for cid, claim in found:
        lines.append(f"- **{cid}** ({claim}):")
        for r, _ in readings:
            c = checks[r].get(cid)
            lines.append(f"  - {r}: {VERDICT_SHORT.get(c.verdict, c.verdict) if c else '-'}"
                         + (f" ({c.key_numbers})" if c else ""))
    if not found:
        lines.append("- (none)")
    lines += ["- The rise of the coordination number during shear at mu_r = 0 (Notes on the data): "
              "the table \"The coordination number at mu_r = 0\" there, and docs/densities.md.",
              "", MARK_END]
    return "\n".join(lines)


def update_report(path, section):
    """Puts `section` into the report between its markers (replacing an earlier one), before
    "## Notes on the data" or at the end."""
    text = Path(path).read_text()
    if MARK_BEGIN in text:
        head, rest = text.split(MARK_BEGIN, 1)
        tail = rest.split(MARK_END, 1)[1] if MARK_END in rest else ""
        text = head + section + tail
    elif "\n## Notes on the data" in text:
        head, tail = text.split("\n## Notes on the data", 1)
        text = head + "\n" + section + "\n\n## Notes on the data" + tail
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    Path(path).write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter,
                                 epilog="See the module's docstring and docs/densities.md.")
    ap.add_argument("--reading", action="append", required=True,
                    help="LABEL=DIR[#SAMPLE][@param=value][+DIR...]: a reading's cases")
    ap.add_argument("--limits", action="append", default=[],
                    help="SAMPLE=DIR: the sample's `dem densities` table (or its folder)")
    ap.add_argument("--mu", help="keep these rolling coefficients only (comma-separated)")
    ap.add_argument("--paper-study", default=str(Path(__file__).resolve().parents[1] /
                                                 "studies" / "paper.json"),
                    help="the study file that reproduces the paper (its setup)")
    ap.add_argument("--out", required=True, help="folder of readings.md and readings.csv")
    ap.add_argument("--paper-report", help="the paper study's REPORT.md: gains (or has replaced) "
                    "a section on its contradicted claims under each reading")
    a = ap.parse_args(argv)
    try:
        limits = {s: (lo, hi) for s, lo, hi in map(read_limits, a.limits)}
        mus = [float(x) for x in a.mu.split(",")] if a.mu else None
        out = Path(a.out)
        readings, checks, texts = [], {}, []
        paper = claims.load_paper(a.paper_study)
        for text in a.reading:
            label, sources = parse_reading(text)
            left_out = []
            rows = merged_rows(sources, limits, mus, left_out)
            if not rows:
                raise InputError(f"--reading {text}: no done case that passed its checks")
            d = write_reading(out, label, rows)
            df = pd.read_csv(d / "summary.csv")
            readings.append((label, df))
            checks[label] = judge_reading(d, paper)
            texts.append(f"- **{label}**: " + "; ".join(
                f"{p}" + (f" (sample {s})" if s else "") +
                "".join(f", {k} = {' or '.join(f'{x:g}' if isinstance(x, float) else str(x) for x in v)}"
                        for k, v in w.items()) for p, s, w in sources) +
                f" ({len(df)} cases" +
                (f"; {len(left_out)} questionable left out: {', '.join(left_out)}"
                 if left_out else "") + ")")
        report_text = None
        if a.paper_report:
            try:
                report_text = Path(a.paper_report).read_text()
            except OSError as e:
                raise InputError(f"{a.paper_report}: {e.strerror}")
    except (InputError, R.ResultsError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if report_text is not None:
        update_report(a.paper_report, pointer_section(report_text, readings, checks,
                                                      f"{out / 'readings.md'}"))
    (out / "readings.md").write_text(report(readings, checks, "\n".join(texts)) + "\n")
    rows = [{"reading": r, "claim": cid, "verdict": c.verdict, "numbers": c.key_numbers}
            for r, _ in readings for cid, c in checks[r].items()]
    pd.DataFrame(rows).to_csv(out / "readings.csv", index=False)
    print(f"wrote {out / 'readings.md'} and {out / 'readings.csv'} ({len(readings)} readings)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
