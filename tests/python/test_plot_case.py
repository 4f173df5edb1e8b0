"""scripts/plot_case.py on synthetic case folders: a drained case draws the vertical displacement,
a constant-volume case (shear.platen "fixed") the stress path tau against sigma_n instead."""
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import plot_case as pc  # noqa: E402


def make_case(root, platen):
    d = Path(root) / platen
    d.mkdir()
    u = np.linspace(0.0, 0.6, 7)
    ts = pd.DataFrame({"shear_disp_mm": u, "shear_stress_kPa": 100 * u + 1,
                       "normal_stress_kPa": 150 + 1000 * u, "vertical_disp_mm": 0.0 * u,
                       "coordination": 3.0 + 0 * u})
    ts.to_csv(d / "timeseries.csv", index=False)
    (d / "config.resolved.json").write_text(json.dumps(
        {"name": platen, "shear": {"platen": platen} if platen == "fixed" else {}}))
    return d


def test_constant_volume_case_draws_its_stress_path(tmp_path):
    fig = pc.draw(make_case(tmp_path, "fixed"))
    ax = fig.axes[1]
    assert "normal stress" in ax.get_xlabel() and "shear stress" in ax.get_ylabel()
    x, y = ax.lines[0].get_data()
    assert np.allclose(x, 150 + 1000 * np.linspace(0, 0.6, 7))
    assert np.allclose(y, 100 * np.linspace(0, 0.6, 7) + 1)


def test_drained_case_draws_the_vertical_displacement(tmp_path):
    fig = pc.draw(make_case(tmp_path, "servo"))
    ax = fig.axes[1]
    assert ax.get_xlabel() == "shear displacement [mm]"
    assert "vertical displacement" in ax.get_ylabel()


def make_critical_state_case(root, reached):
    d = make_case(root, "servo")
    (d / "config.resolved.json").write_text(json.dumps(
        {"name": "cs", "shear": {"until": "critical_state", "steady_window": 0.0002}}))
    (d / "summary.json").write_text(json.dumps(
        {"critical_state_reached": reached, "critical_state_stress_ratio": 0.5}))
    return d


def test_critical_state_case_shades_its_last_window(tmp_path):
    for reached in (True, False):
        root = tmp_path / str(reached)
        root.mkdir()
        fig = pc.draw(make_critical_state_case(root, reached))
        for ax in fig.axes[:2]:
            spans = [p for p in ax.patches if p.get_label() and not p.get_label().startswith("_")]
            assert len(spans) == 1
            x = spans[0].get_xy()[:, 0]
            assert np.isclose(x.min(), 0.4) and np.isclose(x.max(), 0.6)  # the last 0.2 mm
        label = fig.axes[0].patches[0].get_label()
        if reached:
            assert "0.500" in label and "26.6" in label  # atan(0.5) = 26.57 degrees
        else:
            assert "no steady state by the cap (0.60 mm)" in label


def test_drained_case_has_no_window(tmp_path):
    fig = pc.draw(make_case(tmp_path, "servo"))
    assert not fig.axes[0].patches


def test_multi_stage_case_marks_its_stage_peaks(tmp_path):
    d = make_case(tmp_path, "servo")
    (d / "summary.json").write_text(json.dumps(
        {"multi_stage": [{"normal_stress_kPa": 100, "peak_shear_stress_kPa": 80,
                          "shear_disp_at_peak_mm": 0.2},
                         {"normal_stress_kPa": 200, "peak_shear_stress_kPa": 150,
                          "shear_disp_at_peak_mm": 0.5}],
         "multi_stage_phi_deg": 35.0, "multi_stage_c_kPa": 10.0}))
    ax = pc.draw(d).axes[0]
    marks = [ln for ln in ax.lines if ln.get_label().startswith("stage peaks")]
    assert len(marks) == 1
    x, y = marks[0].get_data()
    assert list(x) == [0.2, 0.5] and list(y) == [80, 150]
    assert "35.0" in marks[0].get_label() and "10.0 kPa" in marks[0].get_label()
    assert sorted(t.get_text() for t in ax.texts) == ["100 kPa", "200 kPa"]


def make_protocol_case(root):
    """Two stages (docs/protocol.md): a cycle at constant volume (rows 0-4), then drained (5-8)."""
    d = Path(root) / "protocol"
    d.mkdir()
    u = np.array([0.0, 0.2, 0.0, -0.2, 0.0, 0.1, 0.2, 0.3, 0.4])
    ts = pd.DataFrame({"shear_disp_mm": u, "shear_stress_kPa": [0, 90, 0, -80, 5, 60, 70, 65, 64],
                       "normal_stress_kPa": [150, 200, 170, 160, 140, 150, 150, 150, 150],
                       "vertical_disp_mm": [0, 0, 0, 0, 0, 0.01, 0.02, 0.03, 0.04],
                       "coordination": 3.0 + 0 * u, "step": 1000 + 10 * np.arange(9)})
    ts.to_csv(d / "timeseries.csv", index=False)
    (d / "config.resolved.json").write_text(json.dumps({"name": "protocol", "shear": {}}))
    (d / "summary.json").write_text(json.dumps(
        {"peak_shear_stress_kPa": 70, "protocol_stages": [
            {"stage": 1, "test": "cyclic", "platen": "fixed", "steps": 40},
            {"stage": 2, "test": "monotonic", "platen": "servo", "steps": 40}]}))
    return d


def test_protocol_case_draws_each_stage_and_the_stress_path(tmp_path):
    fig = pc.draw(make_protocol_case(tmp_path))
    tau = fig.axes[0]
    lines = [ln for ln in tau.lines if ln.get_label().startswith("stage ")]
    assert [ln.get_label() for ln in lines] == ["stage 1: cyclic, constant volume",
                                                "stage 2: monotonic, drained"]
    assert list(lines[0].get_xdata()) == [0.0, 0.2, 0.0, -0.2, 0.0]
    assert list(lines[1].get_xdata()) == [0.0, 0.1, 0.2, 0.3, 0.4]  # joined at its first row
    # The peak marked is the last stage's (70 kPa), not the cycle's 90.
    peak = [ln for ln in tau.lines if ln.get_label().startswith("peak")]
    assert peak[0].get_ydata()[0] == 70
    # A stage at constant volume: the third panel is the stress path, each stage in its colour.
    path = fig.axes[2]
    assert "normal stress" in path.get_xlabel()
    assert list(path.lines[0].get_xdata()) == [150, 200, 170, 160, 140]


def test_protocol_of_a_running_case_draws_one_series(tmp_path):
    d = make_protocol_case(tmp_path)
    (d / "summary.json").unlink()
    fig = pc.draw(d)
    assert len(fig.axes[0].lines) == 2  # the series and its peak
    assert "coordination" in fig.axes[2].get_ylabel()
