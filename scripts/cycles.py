#!/usr/bin/python3
"""The cycles of a study's cyclic cases (docs/cyclic.md): every case's cycles.csv gathered into one
table, the cells' means with 95 % Student t intervals cycle by cycle, and a figure.

Usage:
    /usr/bin/python3 scripts/cycles.py RESULTS_DIR [--out DIR]

RESULTS_DIR is a run's results folder (the cases' folders with their cycles.csv), or a committed
one that already holds cycles.csv. Writes into DIR (default RESULTS_DIR):

- cycles.csv: a row per case and cycle: the case, the study's dimensions, replicate, seed, then
  cycles.csv's columns (when RESULTS_DIR's own, it is read, not rewritten);
- cycles_cells.csv: per cell and cycle, for each of the columns below, n, the mean and its 95 %
  interval;
- figures/cycles.png and .pdf: against the cycle, per cell (mean and interval): the largest tau,
  the accumulated vertical displacement at the cycle's end, sigma_n at its end (the response
  under constant volume) and the loop's dissipated energy.

Exit code 2 when no case has cycles.
"""
import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from check_python import require  # noqa: E402 (the packages, before they are imported)

require('matplotlib', 'pandas', 'scipy')

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

import results as R  # noqa: E402

COLUMNS = [("shear_stress_max_kPa", "largest tau [kPa]"),
           ("vertical_disp_end_mm", "vertical displacement at the cycle's end [mm]"),
           ("normal_stress_end_kPa", "sigma_n at the cycle's end [kPa]"),
           ("dissipated_J_per_m", "dissipated energy of the loop [J/m]")]


def gather(res):
    """A row per case and cycle (the cases' own cycles.csv files)."""
    own = R.read_csv(res.path / "cycles.csv")
    if own is not None and "cycle" in own.columns:
        return own, False
    frames = []
    dims = [d.parameter for d in res.dimensions]
    for _, c in res.cases.iterrows():
        if res.summary(c.case) is None:
            continue
        t = R.read_csv(res.path / c.case / "cycles.csv")
        if t is None or not len(t):
            continue
        head = pd.DataFrame({"case": [c.case] * len(t)})
        for d in dims:
            head[d] = c[d]
        head["replicate"], head["seed"] = c.replicate, c.seed
        frames.append(pd.concat([head, t.reset_index(drop=True)], axis=1))
    return (pd.concat(frames, ignore_index=True) if frames else None), True


def cells(table, dims):
    rows = []
    for key, g in table.groupby(dims + ["cycle"], sort=False):
        key = key if isinstance(key, tuple) else (key,)
        row = dict(zip(dims + ["cycle"], key))
        for col, _ in COLUMNS:
            if col in g:
                n, m, _, _, lo, hi = R.mean_interval(g[col].tolist())
                row.update({f"{col}_n": n, f"{col}_mean": m, f"{col}_ci95_low": lo,
                            f"{col}_ci95_high": hi})
        rows.append(row)
    return pd.DataFrame(rows)


def draw(table, dims, stem):
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.0), layout="constrained")
    by = dims if len(dims) > 1 else dims[0]
    for k, (key, g) in enumerate(table.groupby(by, sort=False)):
        key = key if isinstance(key, tuple) else (key,)
        label = ", ".join(f"{d} {R.value_text(v)}" for d, v in zip(dims, key))
        for ax, (col, title) in zip(axes.flat, COLUMNS):
            if f"{col}_mean" not in g:
                continue
            ax.errorbar(g["cycle"], g[f"{col}_mean"],
                        yerr=[g[f"{col}_mean"] - g[f"{col}_ci95_low"],
                              g[f"{col}_ci95_high"] - g[f"{col}_mean"]],
                        marker="o", ms=3, capsize=2, color=f"C{k % 10}", label=label)
            ax.set_xlabel("cycle")
            ax.set_ylabel(title)
    axes.flat[0].legend(fontsize=7)
    fig.suptitle("Cyclic direct shear: mean and 95 % interval over the replicates")
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(stem.with_suffix(".png"), dpi=150)
    fig.savefig(stem.with_suffix(".pdf"))
    plt.close(fig)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("results", help="a study's results folder")
    ap.add_argument("--out", help="folder of the tables and figures/ (default: RESULTS)")
    a = ap.parse_args(argv)
    try:
        res = R.Results(a.results)
    except R.ResultsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    table, made = gather(res)
    if table is None:
        print(f"error: {a.results}: no case has cycles (cycles.csv)", file=sys.stderr)
        return 2
    out = Path(a.out) if a.out else res.path
    out.mkdir(parents=True, exist_ok=True)
    dims = [d.parameter for d in res.dimensions if d.parameter in table.columns]
    if made:
        table.to_csv(out / "cycles.csv", index=False)
    summary = cells(table, dims)
    summary.to_csv(out / "cycles_cells.csv", index=False)
    draw(summary, dims, out / "figures" / "cycles")
    print(f"{len(table)} cycles of {table.case.nunique()} cases -> {out}/cycles.csv, "
          f"cycles_cells.csv, figures/cycles.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
