"""scripts/cycles.py on a synthetic run folder (study.json's cases with their cycles.csv): the
gathered table, the cells' means and Student t intervals cycle by cycle, the figure, a committed
folder's own cycles.csv read back, and the refusal of a folder without cycles."""
import json
from pathlib import Path
import sys

import numpy as np
import pandas as pd
import pytest
from scipy import stats

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import cycles as cy  # noqa: E402


def run_folder(root, with_cycles=True):
    d = Path(root) / "run"
    d.mkdir()
    cases = []
    for mu in (0.0, 0.3):
        for rep in (1, 2, 3):
            cid = f"coarse-mur{mu:g}" + (f"-rep{rep}" if rep > 1 else "")
            cases.append({"id": cid, "cell": f"coarse-mur{mu:g}", "replicate": rep, "seed": rep,
                          "params": {"rolling_friction": mu}})
            (d / cid).mkdir()
            (d / cid / "status.json").write_text('{"state": "done"}')
            (d / cid / "summary.json").write_text('{"peak_shear_stress_kPa": 1.0}')
            if with_cycles:
                pd.DataFrame({"cycle": [1, 2], "shear_stress_max_kPa": [100 + rep, 90 + mu],
                              "vertical_disp_end_mm": [-0.01 * rep, -0.02 * rep],
                              "normal_stress_end_kPa": [150.0, 150.0],
                              "dissipated_J_per_m": [1.0, 0.8]}).to_csv(
                                  d / cid / "cycles.csv", index=False)
    (d / "study.json").write_text(json.dumps({
        "name": "cy", "replicates": 3, "cases": cases,
        "dimensions": [{"parameter": "rolling_friction", "values": [0.0, 0.3]}]}))
    return d


def test_cycles_gathers_and_summarises(tmp_path):
    d = run_folder(tmp_path)
    assert cy.main([str(d)]) == 0
    t = pd.read_csv(d / "cycles.csv")
    assert len(t) == 12 and set(t.rolling_friction) == {0.0, 0.3}
    c = pd.read_csv(d / "cycles_cells.csv")
    row = c[(c.rolling_friction == 0.0) & (c.cycle == 1)].iloc[0]
    x = np.array([101.0, 102.0, 103.0])
    h = stats.t.ppf(0.975, 2) * x.std(ddof=1) / np.sqrt(3)
    assert row.shear_stress_max_kPa_n == 3
    assert row.shear_stress_max_kPa_mean == pytest.approx(102.0)
    assert row.shear_stress_max_kPa_ci95_high == pytest.approx(102.0 + h, rel=1e-12)
    assert row.vertical_disp_end_mm_mean == pytest.approx(-0.02)
    assert (d / "figures" / "cycles.png").stat().st_size > 1000
    # A committed folder: its own cycles.csv is read, not rebuilt.
    committed = tmp_path / "committed"
    committed.mkdir()
    pd.DataFrame({"case": ["a"], "rolling_friction": [0.0], "replicate": [1], "seed": [1],
                  "peak_shear_stress_kPa": [1.0]}).to_csv(committed / "summary.csv", index=False)
    t.to_csv(committed / "cycles.csv", index=False)
    assert cy.main([str(committed)]) == 0
    assert pd.read_csv(committed / "cycles_cells.csv").shape == c.shape


def test_cycles_refuses_a_folder_without_cycles(tmp_path, capsys):
    d = run_folder(tmp_path, with_cycles=False)
    assert cy.main([str(d)]) == 2
    assert "no case has cycles" in capsys.readouterr().err
    assert cy.main([str(tmp_path / "nowhere")]) == 2
