"""scripts/stress_paths.py on a synthetic committed folder: a line per case through its time
series' (sigma_n, tau), one legend entry per cell, and exit code 2 without normal stresses."""
import sys
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import results as R  # noqa: E402
import stress_paths as sp  # noqa: E402


def folder(root, with_sn=True):
    d = Path(root) / "cv"
    (d / "timeseries").mkdir(parents=True)
    rows = []
    for mu in (0.0, 0.3):
        for rep in (1, 2):
            case = f"coarse-mur{mu:g}" + (f"-rep{rep}" if rep > 1 else "")
            rows.append({"case": case, "rolling_friction": mu, "replicate": rep, "seed": rep,
                         "peak_shear_stress_kPa": 1.0})
            u = np.linspace(0.0, 2.0, 5)
            ts = {"shear_disp_mm": u, "shear_stress_kPa": 10 * u * (1 + mu)}
            if with_sn:
                ts["normal_stress_kPa"] = 150 + 100 * u * rep
            pd.DataFrame(ts).to_csv(d / "timeseries" / f"{case}.csv", index=False)
    pd.DataFrame(rows).to_csv(d / "summary.csv", index=False)
    return d


def test_a_line_per_case_from_its_series(tmp_path):
    res = R.Results(folder(tmp_path))
    fig, drawn = sp.draw(res)
    assert drawn == 4
    ax = fig.axes[0]
    paths = [ln for ln in ax.lines if len(ln.get_xdata()) == 5]
    assert len(paths) == 4
    x, y = paths[1].get_data()  # mu_r 0, replicate 2
    assert np.allclose(x, 150 + 200 * np.linspace(0, 2, 5))
    assert np.allclose(y, 10 * np.linspace(0, 2, 5))
    labels = [t.get_text() for t in fig.axes[1].get_legend().get_texts()]
    assert labels == ["rolling_friction 0", "rolling_friction 0.3"]


def test_without_normal_stresses_exit_2(tmp_path, capsys):
    d = folder(tmp_path, with_sn=False)
    assert sp.main([str(d)]) == 2
    assert "no case with a time series with normal_stress_kPa" in capsys.readouterr().err
