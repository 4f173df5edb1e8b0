#!/usr/bin/python3
"""Figures 4-13 of the paper from a granshear study results folder.

Usage:
    /usr/bin/python3 scripts/figures.py RESULTS_DIR [--out DIR] [--map-window K]

RESULTS_DIR is a folder written by `dem study run` (and `dem study collect`): study.json,
summary.csv, timeseries/<case>.csv and one folder per case (see src/study_runner.hpp and
docs/case-format.md). The study's cases must have a `sample` and a `rolling_friction`
parameter; if they have further parameters, the cases at the first value of each are drawn.
Only the CSV and HDF5 outputs are read (summary.csv, timeseries, circles.csv,
porosity_map.csv, final.h5); nothing is recomputed by the engine.

Writes into DIR (default RESULTS_DIR/figures), each as PNG (150 dpi) and PDF:

    fig04_shear_stress            shear stress vs shear displacement, a panel per sample
    fig05_peak_shear_stress       peak shear stress vs mu_r, a line per sample
    fig07_vertical_displacement   vertical displacement vs shear displacement, a panel per sample
    fig08_final_vertical_disp     vertical displacement at the end of shear vs mu_r
    fig09_coordination            coordination number vs shear displacement, a panel per sample
    fig10_final_coordination      coordination number at the end of shear vs mu_r
    fig11_force_chains            force chains after shearing (final.h5), samples x mu_r
    fig12_fabric_roses            contact normal roses after shearing (final.h5), samples x mu_r
    fig13_porosity_maps           porosity maps after shearing (porosity_map.csv, circles.csv)

The map cells can be smaller than a grain (0.25 mm cells, 0.5 mm coarse grains in the quick
study), so fig13 shows by default the porosity of 3 x 3-cell windows around each cell (exact:
the cells have equal areas); --map-window 1 shows the cells themselves.

Sizes in inches (x 150 = pixels), with S samples and M rolling coefficients:
fig04/07/09 (4 S, 4); fig05/08/10 (6.4, 4.4); fig11 and fig13 (3.2 M + 0.8, 2 S + 0.8);
fig12 (2.4 M + 0.8, 2.6 S + 0.8). A missing case leaves its curve out or its panel empty, with a
note on stdout; the list of files written is printed at the end.
"""
import argparse
import io
import json
import math
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import h5py  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402
import pandas as pd  # noqa: E402
from matplotlib import patheffects  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle  # noqa: E402

DPI = 150
SAMPLE_LABELS = {
    "fine": "Sample 1 (fine sand)",
    "coarse": "Sample 2 (coarse sand)",
    "sample3": "Sample 3",
}
MU = "\u03bc$_r$"  # mu_r in labels
SECTOR = (100.0, 160.0)  # the paper's fabric sector [deg]


# --- study and case data ------------------------------------------------------------------------


def note(msg):
    print(f"note: {msg}")


class Study:
    """The cases of a results folder, arranged by sample and rolling coefficient."""

    def __init__(self, results):
        self.results = Path(results)
        meta = json.loads((self.results / "study.json").read_text())
        self.name = meta.get("name", self.results.name)
        cases = meta.get("cases", [])
        if not cases or any("sample" not in c["params"] or "rolling_friction" not in c["params"]
                            for c in cases):
            raise SystemExit(f"error: {self.results}/study.json: the cases need both a 'sample' "
                             "and a 'rolling_friction' parameter")
        order = matrix_order(meta)
        self.samples = ordered_values(cases, "sample", order.get("sample"))
        self.mus = sorted({float(c["params"]["rolling_friction"]) for c in cases})
        fixed = {}
        for c in cases:
            for k, v in c["params"].items():
                if k not in ("sample", "rolling_friction"):
                    fixed.setdefault(k, ordered_values(cases, k, order.get(k))[0])
        if fixed:
            note(f"the study has further parameters; drawing the cases with {fixed}")
        self.grid = {}
        for c in cases:
            p = c["params"]
            if all(p.get(k) == v for k, v in fixed.items()):
                self.grid[(p["sample"], float(p["rolling_friction"]))] = c["id"]
        self.summary = read_csv(self.results / "summary.csv")
        self._cache = {}

    def case(self, sample, mu):
        return self.grid.get((sample, mu))

    def case_dir(self, sample, mu):
        cid = self.case(sample, mu)
        return None if cid is None else self.results / cid

    def timeseries(self, sample, mu):
        cid = self.case(sample, mu)
        if cid is None:
            return None
        key = ("ts", cid)
        if key not in self._cache:
            df = None
            for path in (self.results / "timeseries" / f"{cid}.csv",
                         self.results / cid / "timeseries.csv"):
                df = read_csv(path)
                if df is not None and len(df) > 0:
                    break
            if df is None:
                note(f"{cid}: no time series, skipped")
            self._cache[key] = df
        return self._cache[key]

    def value(self, sample, mu, column):
        """A summary value: summary.csv, else derived from the time series (None if missing)."""
        cid = self.case(sample, mu)
        if cid is None:
            return None
        if self.summary is not None and column in self.summary.columns:
            row = self.summary[self.summary["case"] == cid]
            if len(row) and pd.notna(row[column].iloc[0]):
                return float(row[column].iloc[0])
        ts = self.timeseries(sample, mu)
        if ts is None or len(ts) < 2:
            return None
        derived = {
            "peak_shear_stress_kPa": lambda t: t.shear_stress_kPa.iloc[1:].max(),
            "final_vertical_disp_mm": lambda t: t.vertical_disp_mm.iloc[-1],
            "coordination_final": lambda t: t.coordination.iloc[-1],
        }
        return float(derived[column](ts)) if column in derived else None

    def field_csv(self, sample, mu, name):
        """Rows of the `final` stage of <case>/<name>, or None."""
        d = self.case_dir(sample, mu)
        if d is None:
            return None
        df = read_csv(d / name)
        if df is None:
            note(f"{d.name}: no {name}, panel left empty")
            return None
        return df[df["stage"] == "final"]

    def snapshot(self, sample, mu):
        """Contacts and walls of <case>/final.h5 in mm and N/m, or None."""
        d = self.case_dir(sample, mu)
        if d is None:
            return None
        key = ("h5", d.name)
        if key not in self._cache:
            self._cache[key] = read_snapshot(d / "final.h5")
            if self._cache[key] is None:
                note(f"{d.name}: no readable final.h5, panel left empty")
        return self._cache[key]


def matrix_order(meta):
    """Value order of each matrix parameter, from study.json or the study file it names."""
    matrix = meta.get("matrix")
    if matrix is None and meta.get("file"):
        try:
            matrix = json.loads(Path(meta["file"]).read_text()).get("matrix")
        except (OSError, ValueError):
            matrix = None
    order = {}
    for dim in matrix or []:
        if isinstance(dim, dict) and "parameter" in dim:
            order[dim["parameter"]] = list(dim.get("values", []))
    return order


def ordered_values(cases, key, order=None):
    seen = []
    for c in cases:
        v = c["params"].get(key)
        if v is not None and v not in seen:
            seen.append(v)
    if order:
        seen.sort(key=lambda v: order.index(v) if v in order else len(order))
    return seen


def read_csv(path):
    try:
        return pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError):
        return None


def read_snapshot(path):
    try:
        with h5py.File(path, "r") as f:
            pts = f["contacts/points"][:, :2] * 1e3
            out = {
                "segments": pts.reshape(-1, 2, 2),
                "normal_force": f["contacts/normal_force"][:],
                "normal": f["contacts/normal"][:, :2],
                "wall_a": f["walls/a"][:] * 1e3,
                "wall_b": f["walls/b"][:] * 1e3,
            }
            names = f["walls"].attrs.get("names", b"")
            names = names.decode() if isinstance(names, bytes) else str(names)
            out["wall_names"] = names.split(",") if names else []
            return out
    except (OSError, KeyError):
        return None


def sample_label(name):
    return SAMPLE_LABELS.get(name, str(name))


def mu_label(mu):
    return f"{MU} = {mu:g}"


def mu_colors(mus):
    cmap = plt.get_cmap("viridis")
    n = max(len(mus) - 1, 1)
    return {mu: cmap(0.9 * i / n) for i, mu in enumerate(mus)}


def sample_styles(samples):
    markers = "osD^vP*X"
    return {s: (f"C{i % 10}", markers[i % len(markers)]) for i, s in enumerate(samples)}


# --- line figures --------------------------------------------------------------------------------


def curves_figure(study, column, ylabel, title, mark_peak=False):
    """One panel per sample, one curve per mu_r of a time-series column vs shear displacement."""
    n = len(study.samples)
    fig, axes = plt.subplots(1, n, figsize=(4.0 * n, 4.0), sharey=True, squeeze=False,
                             layout="constrained")
    colors = mu_colors(study.mus)
    for ax, sample in zip(axes[0], study.samples):
        drawn = 0
        for mu in study.mus:
            ts = study.timeseries(sample, mu)
            if ts is None:
                continue
            ax.plot(ts.shear_disp_mm, ts[column], color=colors[mu], lw=1.4, label=mu_label(mu))
            if mark_peak and len(ts) > 1:
                k = ts[column].iloc[1:].idxmax()
                ax.plot(ts.shear_disp_mm[k], ts[column][k], "o", color=colors[mu], ms=4)
            drawn += 1
        if drawn == 0:
            empty_panel(ax, "no data")
        ax.set_title(sample_label(sample))
        ax.set_xlabel("shear displacement [mm]")
        ax.grid(alpha=0.3)
        if drawn:
            ax.legend(fontsize=8, loc="best")
    axes[0][0].set_ylabel(ylabel)
    fig.suptitle(title)
    return fig


def versus_mu_figure(study, column, ylabel, title):
    """One line per sample of a summary value vs mu_r."""
    fig, ax = plt.subplots(figsize=(6.4, 4.4), layout="constrained")
    styles = sample_styles(study.samples)
    for sample in study.samples:
        pts = [(mu, study.value(sample, mu, column)) for mu in study.mus]
        missing = [mu for mu, v in pts if v is None]
        if missing:
            note(f"{column}: {sample} has no value at mu_r = {missing}, left out")
        pts = [(mu, v) for mu, v in pts if v is not None]
        if pts:
            color, marker = styles[sample]
            ax.plot(*zip(*pts), marker=marker, color=color, lw=1.6, label=sample_label(sample))
    ax.set_xlabel(f"rolling resistance coefficient {MU} [-]")
    ax.set_ylabel(ylabel)
    ax.set_xticks(study.mus)
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend()
    return fig


# --- grid figures (samples x mu_r) ---------------------------------------------------------------


def grid_axes(study, panel_w, panel_h, subplot_kw=None, extra_h=0.8):
    rows, cols = len(study.samples), len(study.mus)
    fig, axes = plt.subplots(rows, cols, figsize=(panel_w * cols + 0.8, panel_h * rows + extra_h),
                             squeeze=False, subplot_kw=subplot_kw or {}, layout="constrained")
    return fig, axes


def label_grid(study, axes, polar=False):
    for i, sample in enumerate(study.samples):
        for j, mu in enumerate(study.mus):
            ax = axes[i][j]
            if i == 0:
                ax.set_title(mu_label(mu), fontsize=11, pad=14 if polar else 4)
        if polar:
            axes[i][0].text(-0.32, 0.5, sample_label(sample), transform=axes[i][0].transAxes,
                            rotation=90, ha="center", va="center", fontsize=10)
        else:
            axes[i][0].set_ylabel(f"{sample_label(sample)}\ny [mm]", fontsize=9)
    if not polar:
        for ax in axes[-1]:
            ax.set_xlabel("x [mm]")


def empty_panel(ax, text="no data"):
    """Marks a panel whose case or file is missing (a note says which on stdout)."""
    if ax.name != "polar":  # polar panels keep their angle labels, so that the grid stays aligned
        ax.set_xticks([])
    ax.set_yticks([])
    ax.text(0.5, 0.5, text, transform=ax.transAxes, ha="center", va="center", color="0.4")


def fig_force_chains(study):
    fig, axes = grid_axes(study, 3.2, 2.0)
    snaps = {k: study.snapshot(*k) for k in study.grid}
    forces = [s["normal_force"] for s in snaps.values() if s is not None and len(s["normal_force"])]
    fmax = max((f.max() for f in forces), default=1.0)
    lw_max = 3.0  # line width [pt] of the largest normal force in the figure
    for i, sample in enumerate(study.samples):
        for j, mu in enumerate(study.mus):
            ax, snap = axes[i][j], snaps.get((sample, mu))
            ax.set_aspect("equal")
            if snap is None:
                empty_panel(ax)
                continue
            draw_walls(ax, snap)
            # Rasterised inside the vector PDF: tens of thousands of segments per panel.
            lc = LineCollection(snap["segments"], linewidths=lw_max * snap["normal_force"] / fmax,
                                colors="firebrick", capstyle="round", rasterized=True)
            ax.add_collection(lc)
            set_box_limits(ax, snap)
            ax.text(0.99, 0.99, f"{len(snap['normal_force'])} contacts", transform=ax.transAxes,
                    ha="right", va="top", fontsize=7, color="0.3")
            ax.tick_params(labelsize=7)
    label_grid(study, axes)
    handles = [Line2D([], [], color="firebrick", lw=lw_max * q,
                      label=f"{q * fmax / 1e3:.2g} kN/m") for q in (0.25, 0.5, 1.0)]
    handles.append(Line2D([], [], color="k", lw=1.2, label="walls"))
    bottom = 0.75 / fig.get_figheight()  # room for the legend [fraction of the height]
    fig.get_layout_engine().set(rect=(0, bottom, 1, 1 - bottom))
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=9, frameon=False,
               title="line width proportional to the normal force", title_fontsize=9)
    fig.suptitle("Force chain networks after shearing (ball-ball contacts, final state)")
    return fig


def draw_walls(ax, snap):
    segs = np.stack([snap["wall_a"], snap["wall_b"]], axis=1)
    ax.add_collection(LineCollection(segs, colors="k", linewidths=1.2))


def set_box_limits(ax, snap):
    """The box interior with a margin: the walls, clipped to just above the top platen."""
    a, b = snap["wall_a"], snap["wall_b"]
    xs = np.concatenate([a[:, 0], b[:, 0]])
    top = platen_height(snap)
    ys = np.concatenate([a[:, 1], b[:, 1]])
    if top is None:
        top = ys.max()
    margin = 0.04 * (xs.max() - xs.min())
    ax.set_xlim(xs.min() - margin, xs.max() + margin)
    ax.set_ylim(ys.min() - margin, top + 2 * margin)


def platen_height(snap):
    names = snap["wall_names"]
    if "top_platen" in names:
        k = names.index("top_platen")
        return 0.5 * (snap["wall_a"][k, 1] + snap["wall_b"][k, 1])
    return None


def shear_plane_height(snap):
    names = snap["wall_names"]
    ys = [snap["wall_a"][names.index(n), 1] for n in ("extension_leading", "extension_trailing")
          if n in names]
    return float(np.mean(ys)) if ys else None


def contact_angles(normals):
    """Contact normal directions in [0, 180) deg, counter-clockwise from +x."""
    return np.degrees(np.arctan2(normals[:, 1], normals[:, 0])) % 180.0


def fig_fabric_roses(study):
    fig, axes = grid_axes(study, 2.4, 2.6, subplot_kw={"projection": "polar"})
    edges = np.arange(0.0, 181.0, 10.0)
    roses = {}
    for key in study.grid:
        snap = study.snapshot(*key)
        if snap is not None and len(snap["normal"]):
            counts, _ = np.histogram(contact_angles(snap["normal"]), bins=edges)
            roses[key] = counts / counts.sum()
    rmax = max((r.max() for r in roses.values()), default=0.1) * 1.1
    width = np.radians(10.0)
    mids = np.radians(np.arange(5.0, 360.0, 10.0))
    in_sector = np.array([SECTOR[0] <= (m % 180.0) < SECTOR[1] for m in np.degrees(mids)])
    for i, sample in enumerate(study.samples):
        for j, mu in enumerate(study.mus):
            ax, rose = axes[i][j], roses.get((sample, mu))
            ax.set_xticks(np.radians(np.arange(0, 360, 45)))
            ax.tick_params(labelsize=7, pad=0)
            ax.set_yticklabels([])
            ax.set_ylim(0, rmax)
            if rose is None:
                empty_panel(ax)
                continue
            full = np.concatenate([rose, rose])  # mirrored to 360 deg
            for lo in (SECTOR[0], SECTOR[0] + 180.0):
                ax.bar(np.radians(lo), rmax, width=np.radians(SECTOR[1] - SECTOR[0]),
                       align="edge", color="orange", alpha=0.18, lw=0)
            ax.bar(mids, full, width=width, color=np.where(in_sector, "darkorange", "steelblue"),
                   edgecolor="white", lw=0.4)
            share = rose[(edges[:-1] >= SECTOR[0]) & (edges[:-1] < SECTOR[1])].sum()
            ax.text(0.5, -0.13, f"[100,160)\u00b0: {100 * share:.1f} %", transform=ax.transAxes,
                    ha="center", va="top", fontsize=8.5, color="darkorange", weight="bold")
    label_grid(study, axes, polar=True)
    fig.suptitle("Contact normal fabric after shearing (10\u00b0 bins, fraction of contacts, "
                 "mirrored; shaded: the [100\u00b0, 160\u00b0) sector and its share)")
    return fig


def fig_porosity_maps(study, window=3):
    fig, axes = grid_axes(study, 3.2, 2.0)
    maps = {}
    for key in study.grid:
        m = study.field_csv(*key, "porosity_map.csv")
        if m is not None and len(m):
            xe, ye, grid = map_grid(m)
            maps[key] = (xe, ye, window_mean(grid, window))
    values = np.concatenate([g[np.isfinite(g)] for _, _, g in maps.values()] or [[0.1, 0.3]])
    vmin = math.floor(np.percentile(values, 2) * 20) / 20
    vmax = math.ceil(np.percentile(values, 98) * 20) / 20
    mesh = None
    outline = [patheffects.withStroke(linewidth=1.6, foreground="black")]
    for i, sample in enumerate(study.samples):
        for j, mu in enumerate(study.mus):
            ax = axes[i][j]
            ax.set_aspect("equal")
            if (sample, mu) not in maps:
                empty_panel(ax)
                continue
            xe, ye, grid = maps[(sample, mu)]
            mesh = ax.pcolormesh(xe, ye, grid, cmap="magma", vmin=vmin, vmax=vmax)
            circles = study.field_csv(sample, mu, "circles.csv")
            for c in ([] if circles is None else circles.itertuples()):
                ax.add_patch(Circle((c.x_mm, c.y_mm), c.radius_mm, fill=False, ec="white", lw=0.9))
                ax.text(c.x_mm, c.y_mm, f"{c.porosity:.3f}", ha="center", va="center",
                        fontsize=7, color="white", path_effects=outline)
            snap = study.snapshot(sample, mu)
            yc = None if snap is None else shear_plane_height(snap)
            if yc is not None:
                ax.axhline(yc, color="cyan", ls="--", lw=0.9)
            ax.set_xlim(xe[0], xe[-1])
            ax.set_ylim(ye[0], ye[-1])
            ax.tick_params(labelsize=7)
    label_grid(study, axes)
    if mesh is not None:
        what = "cells" if window == 1 else f"windows of {window} x {window} cells"
        fig.colorbar(mesh, ax=axes, location="bottom", shrink=0.4, aspect=40,
                     label=f"porosity [-] ({what} of porosity_map.csv)")
    fig.suptitle("Porosity after shearing: the region both box halves cover, with the "
                 "measurement circles (white, their porosity) and the shear plane (dashed)")
    return fig


def window_mean(grid, k):
    """Mean over k x k cells around each cell (k odd): the porosity of that window, since the
    cells have equal areas. k = 1 returns the cells."""
    if k <= 1:
        return grid
    h = k // 2
    pad = np.pad(grid, h, mode="constant", constant_values=np.nan)
    ny, nx = grid.shape
    stack = [pad[a:a + ny, b:b + nx] for a in range(k) for b in range(k)]
    with np.errstate(invalid="ignore"):
        return np.nanmean(stack, axis=0)


def map_grid(m):
    """Cell edges (x, y in mm) and the porosity array [iy, ix] of one stage of porosity_map.csv."""
    nx, ny = int(m.ix.max()) + 1, int(m.iy.max()) + 1
    grid = np.full((ny, nx), np.nan)
    grid[m.iy.to_numpy(int), m.ix.to_numpy(int)] = m.porosity.to_numpy()
    xc = m.groupby("ix").x_mm.first().reindex(range(nx)).to_numpy()
    yc = m.groupby("iy").y_mm.first().reindex(range(ny)).to_numpy()
    return centres_to_edges(xc), centres_to_edges(yc), grid


def centres_to_edges(c):
    if len(c) == 1:
        return np.array([c[0] - 0.5, c[0] + 0.5])
    h = np.diff(c)
    return np.concatenate([[c[0] - h[0] / 2], c[:-1] + h / 2, [c[-1] + h[-1] / 2]])


# --- driver --------------------------------------------------------------------------------------


def build_figures(study, map_window=3):
    """(file stem, function making the figure) for every figure, in paper order."""
    t = f"{study.name} study"
    return [
        ("fig04_shear_stress", lambda: curves_figure(
            study, "shear_stress_kPa", "shear stress [kPa]",
            f"Shear stress vs shear displacement ({t}; dots: peaks)", mark_peak=True)),
        ("fig05_peak_shear_stress", lambda: versus_mu_figure(
            study, "peak_shear_stress_kPa", "peak shear stress [kPa]",
            f"Peak shear stress vs {MU} ({t})")),
        ("fig07_vertical_displacement", lambda: curves_figure(
            study, "vertical_disp_mm", "vertical displacement [mm] (dilation > 0)",
            f"Vertical vs shear displacement ({t})")),
        ("fig08_final_vertical_disp", lambda: versus_mu_figure(
            study, "final_vertical_disp_mm", "vertical displacement after shearing [mm]",
            f"Vertical displacement after shearing vs {MU} ({t})")),
        ("fig09_coordination", lambda: curves_figure(
            study, "coordination", "coordination number Z = 2 Nc / Np [-]",
            f"Coordination number vs shear displacement ({t})")),
        ("fig10_final_coordination", lambda: versus_mu_figure(
            study, "coordination_final", "coordination number after shearing [-]",
            f"Coordination number after shearing vs {MU} ({t})")),
        ("fig11_force_chains", lambda: fig_force_chains(study)),
        ("fig12_fabric_roses", lambda: fig_fabric_roses(study)),
        ("fig13_porosity_maps", lambda: fig_porosity_maps(study, map_window)),
    ]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", help="study results folder (with study.json)")
    ap.add_argument("--out", help="output folder (default RESULTS_DIR/figures)")
    ap.add_argument("--map-window", type=int, default=3, metavar="K",
                    help="fig13: porosity of K x K-cell windows (odd K; 1: the cells; default 3)")
    args = ap.parse_args(argv)
    study = Study(args.results)
    out = Path(args.out) if args.out else study.results / "figures"
    out.mkdir(parents=True, exist_ok=True)
    for key in ((s, m) for s in study.samples for m in study.mus):
        if key not in study.grid:
            note(f"no case for sample {key[0]}, mu_r {key[1]:g} in study.json")
        elif not (study.results / study.grid[key]).is_dir():
            note(f"case folder {study.grid[key]} missing")
    written = []
    if args.map_window < 1 or args.map_window % 2 == 0:
        ap.error("--map-window must be an odd number >= 1")
    for stem, make in build_figures(study, args.map_window):
        fig = make()
        for ext in ("png", "pdf"):
            path = out / f"{stem}.{ext}"
            if ext == "pdf":
                # No creation date in the PDF: the same data give the same file.
                fig.savefig(path, dpi=DPI, metadata={"CreationDate": None})
            else:
                # A 256-colour palette: a third of the size for the same look (the plots use
                # few colours; the colour maps have 256 entries).
                buf = io.BytesIO()
                fig.savefig(buf, dpi=DPI, format="png")
                buf.seek(0)
                Image.open(buf).convert("RGB").quantize(256).save(path, optimize=True)
            written.append(path)
        plt.close(fig)
    print("files written:")
    for path in written:
        print(f"  {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
