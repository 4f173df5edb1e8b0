#!/usr/bin/python3
"""One direct shear case on one page: shear stress, vertical displacement and coordination number
against shear displacement, and the specimen after shearing with its force chains.

Usage:
    /usr/bin/python3 scripts/plot_case.py CASE_DIR [--out STEM]

CASE_DIR is the output folder of `dem run` or a case folder of a study's results (timeseries.csv,
and final.h5 and summary.json when the case has finished). Writes STEM.png (150 dpi) and STEM.pdf,
by default CASE_DIR/case.png and CASE_DIR/case.pdf, a 10 x 7.5 inch page of four panels:

    shear stress [kPa]           against shear displacement [mm], the peak marked
    vertical displacement [mm]   against shear displacement (dilation > 0)
    coordination number Z        against shear displacement
    final specimen               the disks of final.h5 (grey), the ball-ball contact forces as
                                 lines of width proportional to the normal force (red), the walls

A constant-volume case (shear.platen "fixed", docs/case-format.md) has no vertical displacement:
its second panel is the stress path instead, shear stress against normal stress [kPa], from the
confined state (marked) to the end.

A cyclic shear (shear.cyclic_amplitude, docs/cyclic.md) draws its hysteresis loops in the same
panels (tau and dy against u, which goes back and forth between +-A).

A multi-stage test (shear.reload_stresses, docs/multi-stage.md) has each stage's peak marked
with its normal stress, and the line through them (phi, c) in the legend.

A shear to the critical state (shear.until "critical_state", docs/critical-state.md) has its last
window shaded on the shear stress and vertical displacement panels: green with the window's mean
tau / sigma_n and phi_cs where the steady state held, orange where the cap ended the shear.

A protocol of several shear stages (shear.protocol, docs/protocol.md) draws each stage in its own
colour, named in the legend (its test and whether drained or at constant volume); with a stage at
constant volume the third panel is the stress path instead of Z. The stages are known from
summary.json: a case still running draws its rows in one colour.

A case that is still running is drawn up to its last row, its specimen panel marked as not yet
available. A folder without a readable timeseries.csv is refused with exit code 2.
"""
import argparse
import io
import sys
from pathlib import Path

from check_python import require  # noqa: E402 (the packages, before they are imported)

require('matplotlib', 'h5py', 'numpy', 'PIL', 'pandas', 'scipy')

import matplotlib

matplotlib.use("Agg")
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402
from matplotlib.collections import EllipseCollection, LineCollection  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from results import read_csv, read_json  # noqa: E402

DPI = 150


def read_final(path):
    """Disks, contacts and walls of final.h5 in mm and N/m, or None."""
    try:
        with h5py.File(path, "r") as f:
            return {
                "position": f["particles/position"][:, :2] * 1e3,
                "radius": f["particles/radius"][:] * 1e3,
                "segments": (f["contacts/points"][:, :2] * 1e3).reshape(-1, 2, 2),
                "normal_force": f["contacts/normal_force"][:],
                "wall_a": f["walls/a"][:] * 1e3,
                "wall_b": f["walls/b"][:] * 1e3,
            }
    except (OSError, KeyError):
        return None


def title_of(case_dir, summary, config):
    name = (summary or {}).get("case") or (config or {}).get("name") or case_dir.name
    parts = [str(name)]
    sample = (config or {}).get("sample", {})
    if sample.get("name"):
        parts.append(f"sample {sample['name']} (seed {sample.get('seed', '?')})")
    mu = ((config or {}).get("contact", {}).get("ball_ball", {}) or {}).get("rolling_friction")
    if mu is not None:
        parts.append(f"\u03bc$_r$ = {mu:g}")
    if (config or {}).get("normal_stress") is not None:
        parts.append(f"{config['normal_stress'] / 1e3:g} kPa")
    if summary is None:
        parts.append("not finished")
    return ", ".join(parts)


def stress_path(ax, ts):
    """tau against sigma_n of a constant-volume case, from the confined state (marked)."""
    ax.set_xlabel("normal stress \u03c3$_n$ [kPa]")
    ax.set_ylabel("shear stress \u03c4 [kPa]")
    ax.set_title("stress path (constant volume)", fontsize=9)
    ax.grid(alpha=0.3)
    if not {"normal_stress_kPa", "shear_stress_kPa"} <= set(ts.columns):
        ax.text(0.5, 0.5, "no normal_stress_kPa or shear_stress_kPa", transform=ax.transAxes,
                ha="center")
        return
    ax.plot(ts.normal_stress_kPa, ts.shear_stress_kPa, color="C0", lw=1.4)
    ax.plot(ts.normal_stress_kPa.iloc[0], ts.shear_stress_kPa.iloc[0], "s", color="C2", ms=5,
            label=f"confined: {ts.normal_stress_kPa.iloc[0]:.0f} kPa")
    ax.legend(fontsize=8)
    ax.set_xlim(left=0)


def stage_peaks(ax, summary):
    """A multi-stage test (shear.reload_stresses, docs/multi-stage.md): each stage's peak marked
    and labelled with its normal stress, and the line through them in the legend."""
    stages = (summary or {}).get("multi_stage")
    if not stages:
        return
    u = [s["shear_disp_at_peak_mm"] for s in stages]
    tau = [s["peak_shear_stress_kPa"] for s in stages]
    phi, c = summary.get("multi_stage_phi_deg"), summary.get("multi_stage_c_kPa")
    label = "stage peaks"
    if phi is not None and c is not None:
        label += f" (\u03c6 {phi:.1f}\u00b0, c {c:.1f} kPa)"
    ax.plot(u, tau, "s", color="C2", ms=5, label=label)
    for s in stages:
        ax.annotate(f"{s['normal_stress_kPa']:g} kPa", (s["shear_disp_at_peak_mm"],
                                                         s["peak_shear_stress_kPa"]),
                    textcoords="offset points", xytext=(0, 6), ha="center", fontsize=7)
    ax.legend(fontsize=8)


def critical_state_window(ax_tau, ax_dy, summary, config, u):
    """A shear to the critical state (shear.until, docs/critical-state.md): the last window
    shaded on the tau and dy panels, labelled with its mean stress ratio and phi_cs, or with
    "no steady state by the cap"."""
    shear = (config or {}).get("shear") or {}
    if shear.get("until") != "critical_state" or not summary or not len(u):
        return
    window = 1e3 * float(shear.get("steady_window", 0.001))
    end = float(u.iloc[-1])
    ratio = summary.get("critical_state_stress_ratio")
    if summary.get("critical_state_reached"):
        label = "critical state"
        if ratio is not None:
            label += (f": \u03c4/\u03c3$_n$ {ratio:.3f}, "
                      f"\u03c6$_{{cs}}$ {np.degrees(np.arctan(ratio)):.1f}\u00b0")
        color = "C2"
    else:
        label = f"no steady state by the cap ({end:.2f} mm)"
        color = "C1"
    for ax in (ax_tau, ax_dy):
        if ax is not None:
            ax.axvspan(end - window, end, color=color, alpha=0.15, label=label)
    ax_tau.legend(fontsize=8)


def protocol_stages(summary, ts):
    """shear.protocol's stages (docs/protocol.md) as (label, row mask) pairs, from summary.json's
    protocol_stages (the steps of each) and the time series' step column; None without them."""
    stages = (summary or {}).get("protocol_stages")
    if not stages or "step" not in ts.columns:
        return None
    out, lo, end = [], -np.inf, ts.step.iloc[0]
    for st in stages:
        end += st["steps"]
        how = "constant volume" if st.get("platen") == "fixed" else "drained"
        out.append((f"stage {st['stage']}: {st['test'].replace('_', ' ')}, {how}",
                    (ts.step > lo) & (ts.step <= end)))
        lo = end
    return out


def draw_stages(axes, stages, ts, columns):
    """Each stage's rows in its own colour on each (axis, x column, y column), joined to the
    stage before it at its first row."""
    for (ax, x, y) in columns:
        if x not in ts.columns or y not in ts.columns:
            continue
        for k, (label, mask) in enumerate(stages):
            rows = np.flatnonzero(mask.to_numpy())
            if not len(rows):
                continue
            rows = np.concatenate([[rows[0] - 1], rows]) if rows[0] > 0 else rows
            ax.plot(ts[x].iloc[rows], ts[y].iloc[rows], color=f"C{k}", lw=1.4, label=label)


def draw(case_dir):
    """The figure of a case, or SystemExit(2) if it cannot be drawn."""
    ts = read_csv(case_dir / "timeseries.csv")
    if ts is None or not len(ts) or "shear_disp_mm" not in ts.columns:
        raise SystemExit(f"error: {case_dir}: no readable timeseries.csv with shear_disp_mm; "
                         "nothing to draw (is this a case folder of `dem run`?)")
    summary = read_json(case_dir / "summary.json")
    config = read_json(case_dir / "config.resolved.json")
    fig, axes = plt.subplots(2, 2, figsize=(10.0, 7.5), layout="constrained")
    u = ts.shear_disp_mm
    panels = [("shear_stress_kPa", "shear stress [kPa]"),
              ("vertical_disp_mm", "vertical displacement [mm] (dilation > 0)"),
              ("coordination", "coordination number Z = 2 Nc / Np [-]")]
    constant_volume = ((config or {}).get("shear") or {}).get("platen") == "fixed"
    stages = protocol_stages(summary, ts)
    stage_cv = bool(stages) and any(st.get("platen") == "fixed"
                                    for st in summary["protocol_stages"])
    if constant_volume:
        panels[1] = None
    if stages:
        panels = [p and (p[0], p[1], True) for p in panels]
        if stage_cv:
            panels[2] = None
    for ax, panel in zip([axes[0][0], axes[0][1], axes[1][0]], panels):
        if panel is None:
            continue
        col, label = panel[:2]
        ax.set_xlabel("shear displacement [mm]")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        if col not in ts.columns:
            ax.text(0.5, 0.5, f"no column {col}", transform=ax.transAxes, ha="center")
            continue
        if len(panel) > 2:
            draw_stages(ax, stages, ts, [(ax, "shear_disp_mm", col)])
        else:
            ax.plot(u, ts[col], color="C0", lw=1.4)
    if "shear_stress_kPa" in ts.columns and len(ts) > 1:
        # The peak of the test (with stages: of the last, the one summary.json reports).
        rows = ts.shear_stress_kPa.iloc[1:] if not stages else ts.shear_stress_kPa[stages[-1][1]]
        k = rows.idxmax()
        axes[0][0].plot(u[k], ts.shear_stress_kPa[k], "o", color="C3", ms=5,
                        label=f"peak {ts.shear_stress_kPa[k]:.1f} kPa at {u[k]:.3f} mm")
        axes[0][0].legend(fontsize=8)
    if constant_volume:
        stress_path(axes[0][1], ts)
    if stage_cv:
        ax = axes[1][0]
        ax.set_xlabel("normal stress [kPa]")
        ax.set_ylabel("shear stress [kPa]")
        ax.grid(alpha=0.3)
        ax.set_title("stress path", fontsize=9)
        draw_stages(ax, stages, ts, [(ax, "normal_stress_kPa", "shear_stress_kPa")])
    critical_state_window(axes[0][0], axes[0][1] if not constant_volume else None, summary,
                          config, u)
    stage_peaks(axes[0][0], summary)
    ax = axes[1][1]
    ax.set_aspect("equal")
    snap = read_final(case_dir / "final.h5")
    if snap is None:
        ax.text(0.5, 0.5, "no final.h5 (the case has not finished)", transform=ax.transAxes,
                ha="center", va="center", color="0.4")
        ax.set_xticks([])
        ax.set_yticks([])
    else:
        d = 2 * snap["radius"]
        ax.add_collection(EllipseCollection(d, d, np.zeros_like(d), units="xy",
                                            offsets=snap["position"], transOffset=ax.transData,
                                            facecolors="0.85", edgecolors="0.6", linewidths=0.2,
                                            rasterized=True))
        fmax = snap["normal_force"].max() if len(snap["normal_force"]) else 1.0
        ax.add_collection(LineCollection(snap["segments"],
                                         linewidths=3.0 * snap["normal_force"] / fmax,
                                         colors="firebrick", capstyle="round", rasterized=True))
        segs = np.stack([snap["wall_a"], snap["wall_b"]], axis=1)
        ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2))
        pts = np.concatenate([snap["wall_a"], snap["wall_b"]])
        margin = 0.04 * (pts[:, 0].max() - pts[:, 0].min())
        ax.set_xlim(pts[:, 0].min() - margin, pts[:, 0].max() + margin)
        ax.set_ylim(pts[:, 1].min() - margin, pts[:, 1].max() + margin)
        ax.set_xlabel("x [mm]")
        ax.set_ylabel("y [mm]")
        ax.set_title(f"after shearing: {len(d)} disks, {len(snap['normal_force'])} contacts\n"
                     f"(line width: normal force; largest {fmax / 1e3:.2g} kN/m)", fontsize=9)
    fig.suptitle(title_of(case_dir, summary, config), fontsize=11)
    return fig


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("case", help="a case folder (dem run --out, or <results>/<case>)")
    ap.add_argument("--out", help="output file stem (default CASE_DIR/case)")
    args = ap.parse_args(argv)
    case_dir = Path(args.case)
    if not case_dir.is_dir():
        print(f"error: {case_dir}: no such folder", file=sys.stderr)
        return 2
    try:
        fig = draw(case_dir)
    except SystemExit as e:
        print(e, file=sys.stderr)
        return 2
    stem = Path(args.out) if args.out else case_dir / "case"
    stem.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(f"{stem}.pdf", dpi=DPI, metadata={"CreationDate": None})
    buf = io.BytesIO()
    fig.savefig(buf, dpi=DPI, format="png")
    buf.seek(0)
    Image.open(buf).convert("RGB").quantize(256).save(f"{stem}.png", optimize=True)
    plt.close(fig)
    print(f"wrote {stem}.png and {stem}.pdf")
    return 0


if __name__ == "__main__":
    sys.exit(main())
