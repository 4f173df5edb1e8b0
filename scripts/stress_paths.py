#!/usr/bin/python3
"""The stress paths of a study's constant-volume cases (docs/constant-volume.md): shear stress
against normal stress, every case as a line from its confined state (a dot), one colour per cell;
beside it the normal stress against the shear displacement.

Usage:
    /usr/bin/python3 scripts/stress_paths.py RESULTS_DIR [--out STEM]

RESULTS_DIR is a study's results folder (a run's, or a committed one with timeseries/). Writes
STEM.png (150 dpi) and STEM.pdf, by default RESULTS_DIR/figures/stress_paths. A folder without a
case whose time series has normal_stress_kPa is refused with exit code 2.
"""
import argparse
import sys
from pathlib import Path

from check_python import require  # noqa: E402 (the packages, before they are imported)

require('matplotlib', 'pandas')

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
import results as R  # noqa: E402


def cell_label(res, row):
    return ", ".join(f"{d.parameter} {R.value_text(row[d.parameter])}" for d in res.dimensions)


def draw(res):
    """The figure, or SystemExit(2) without a path to draw."""
    fig, (ax_path, ax_sn) = plt.subplots(1, 2, figsize=(11.0, 4.8), layout="constrained")
    drawn = 0
    for k, (_, row) in enumerate(res.cells().iterrows()):
        color = f"C{k % 10}"
        label = cell_label(res, row)
        for case in row["cases"]:
            ts = res.timeseries(case)
            if ts is None or "normal_stress_kPa" not in ts.columns:
                continue
            ax_path.plot(ts.normal_stress_kPa, ts.shear_stress_kPa, color=color, lw=1.0,
                         label=label)
            ax_path.plot(ts.normal_stress_kPa.iloc[0], ts.shear_stress_kPa.iloc[0], "o",
                         color=color, ms=3)
            ax_sn.plot(ts.shear_disp_mm, ts.normal_stress_kPa, color=color, lw=1.0, label=label)
            label = None  # one legend entry per cell
            drawn += 1
    if drawn == 0:
        raise SystemExit(f"error: {res.path}: no case with a time series with normal_stress_kPa; "
                         "nothing to draw")
    ax_path.set_xlabel("normal stress \u03c3$_n$ [kPa]")
    ax_path.set_ylabel("shear stress \u03c4 [kPa]")
    ax_path.set_title("stress paths (dot: the confined state)", fontsize=10)
    ax_sn.set_xlabel("shear displacement [mm]")
    ax_sn.set_ylabel("normal stress \u03c3$_n$ [kPa]")
    for ax in (ax_path, ax_sn):
        ax.grid(alpha=0.3)
    ax_sn.legend(fontsize=8)
    fig.suptitle(f"{res.name}: {drawn} cases", fontsize=11)
    return fig, drawn


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="a study's results folder")
    ap.add_argument("--out", help="output stem (default RESULTS_DIR/figures/stress_paths)")
    a = ap.parse_args(argv)
    try:
        res = R.Results(a.results)
    except R.ResultsError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    try:
        fig, drawn = draw(res)
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    stem = Path(a.out) if a.out else Path(a.results) / "figures" / "stress_paths"
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(f"{stem}.png", dpi=150)
    fig.savefig(f"{stem}.pdf")
    print(f"wrote {stem}.png and {stem}.pdf ({drawn} cases)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
