"""scripts/setting_compare.py on synthetic committed-style folders (summary.csv only): Welch's
interval and p against scipy's t-test and a textbook example, Holm's procedure, the equivalence
verdict in pooled sd units, and the side-by-side claim verdicts of two reports."""
import math
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import setting_compare as sc  # noqa: E402


def folder(root, name, cells):
    """cells: {(sample, mu): {metric: values}} -> a folder with summary.csv."""
    rows = []
    for (sample, mu), metrics in cells.items():
        n = len(next(iter(metrics.values())))
        for k in range(n):
            row = {"case": f"{sample}-mur{mu:g}" + (f"-rep{k + 1}" if k else ""),
                   "sample": sample, "rolling_friction": mu, "replicate": k + 1, "seed": k + 1}
            row.update({m: v[k] for m, v in metrics.items()})
            rows.append(row)
    d = Path(root) / name
    d.mkdir()
    pd.DataFrame(rows).to_csv(d / "summary.csv", index=False)
    return d


def test_welch_against_scipy_and_a_textbook_example():
    a = [19.1, 20.3, 21.7, 18.9, 20.0]
    b = [22.4, 21.9, 25.1, 23.0, 22.2, 24.6, 23.3]
    d, lo, hi, p, pooled = sc.welch(a, b)
    assert d == pytest.approx(np.mean(b) - np.mean(a))
    assert p == pytest.approx(stats.ttest_ind(b, a, equal_var=False).pvalue, rel=1e-10)
    # The interval from the Welch-Satterthwaite dof, computed here by hand.
    va, vb = np.var(a, ddof=1) / 5, np.var(b, ddof=1) / 7
    dof = (va + vb) ** 2 / (va ** 2 / 4 + vb ** 2 / 6)
    h = stats.t.ppf(0.975, dof) * math.sqrt(va + vb)
    assert (lo, hi) == pytest.approx((d - h, d + h), rel=1e-12)
    assert pooled == pytest.approx(math.sqrt((4 * np.var(a, ddof=1) + 6 * np.var(b, ddof=1)) / 10))
    # Textbook: samples 1, 2, 3, 4 and 3, 4, 5, 6 (equal sds): d = 2, se = sqrt(5/6),
    # dof = 6, t = 2.19089, two-sided p = 0.0710.
    d, lo, hi, p, _ = sc.welch([1, 2, 3, 4], [3, 4, 5, 6])
    assert d == 2 and p == pytest.approx(0.0710, abs=2e-4)
    assert hi - lo == pytest.approx(2 * 2.446912 * math.sqrt(5 / 6), rel=1e-6)
    assert all(math.isnan(x) for x in sc.welch([1.0], [2.0, 3.0]))


def test_holm_steps_down():
    # m = 4: 0.01 <= 0.05/4, 0.015 <= 0.05/3, 0.03 > 0.05/2 stops: the last two stay.
    assert sc.holm([0.03, 0.01, 0.5, 0.015]) == [False, True, False, True]
    assert sc.holm([float("nan"), 0.001]) == [False, True]
    assert sc.holm([0.03, 0.04]) == [False, False]  # 0.03 > 0.05/2
    assert sc.holm([0.02, 0.04]) == [True, True]  # 0.02 <= 0.05/2, then 0.04 <= 0.05


def test_verdicts_of_cells(tmp_path):
    rng = np.random.default_rng(3)
    base = rng.normal(0.0, 1.0, 40)
    ref = folder(tmp_path, "ref", {("fine", 0.0): {"peak": list(100 + base[:20]),
                                                    "dy": list(0.2 + 0.01 * base[20:])}})
    # peak: the same values shifted by 0.01 sd, 20 and 20 replicates: equivalent at 0.5 sd?
    # dy: shifted by 5 sds: differs.
    cand = folder(tmp_path, "cand", {("fine", 0.0): {"peak": list(100.01 + base[:20]),
                                                      "dy": list(0.25 + 0.01 * base[20:])},
                                     ("fine", 0.4): {"peak": [1.0, 2.0], "dy": [0.1, 0.2]}})
    t = sc.compare(sc.read_cells(ref, ["peak", "dy"]), sc.read_cells(cand, ["peak", "dy"]),
                   ["peak", "dy"], 1.0)
    assert len(t) == 2  # the cell in common only
    peak = t[t.metric == "peak"].iloc[0]
    dy = t[t.metric == "dy"].iloc[0]
    assert peak.difference == pytest.approx(0.01, abs=1e-9)
    # 20 + 20 replicates of one sd: the interval is +-0.65 sd wide, inside +-1 sd.
    assert peak.verdict == "equivalent" and peak.resolvable_margin_sd < 1.0
    assert dy.verdict == "differs"
    assert dy.difference_sd == pytest.approx(0.05 / dy.pooled_sd)
    t = sc.compare(sc.read_cells(ref, ["peak"]), sc.read_cells(cand, ["peak"]), ["peak"], 0.5)
    assert t.iloc[0].verdict == "not resolved"


def test_claim_verdicts_side_by_side(tmp_path):
    head = ("# Reproduction report\n\n### Verdicts at a glance\n\n| claim |  | verdict | "
            "estimates |\n|---|---|---|---|\n")
    (tmp_path / "a.md").write_text(head + "| C1.1 | Peak grows | reproduced | x |\n"
                                   "| C2.6 | Sample 3 weakest | contradicted | y |\n\n### Next\n")
    (tmp_path / "b.md").write_text(head + "| C1.1 | Peak grows | reproduced | x |\n"
                                   "| C2.6 | Sample 3 weakest | not resolved | y |\n")
    ref, cand = sc.read_verdicts(tmp_path / "a.md"), sc.read_verdicts(tmp_path / "b.md")
    assert ref == {"C1.1": ("Peak grows", "reproduced"),
                   "C2.6": ("Sample 3 weakest", "contradicted")}
    table = pd.DataFrame(columns=["verdict"])
    text = sc.markdown(table, 0.5, (ref, cand))
    assert "Claim verdicts: 1 of 2 the same." in text
    assert "| C2.6 | Sample 3 weakest | contradicted | not resolved (differs) |" in text


def test_bad_input_exits_2(tmp_path, capsys):
    assert sc.main([str(tmp_path / "missing"), str(tmp_path / "missing")]) == 2
    ref = folder(tmp_path, "ref", {("fine", 0.0): {"peak": [1.0, 2.0]}})
    other = folder(tmp_path, "other", {("coarse", 0.0): {"peak": [1.0, 2.0]}})
    assert sc.main([str(ref), str(other), "--metrics", "peak"]) == 2
    assert "no cell (sample, rolling_friction) in common" in capsys.readouterr().err
    assert sc.main([str(ref), str(ref), "--metrics", "peak", "--margin", "0"]) == 2
    (tmp_path / "r.md").write_text("# no table\n")
    assert sc.main([str(ref), str(ref), "--metrics", "peak", "--reference-report",
                    str(tmp_path / "r.md"), "--candidate-report", str(tmp_path / "r.md")]) == 2
    assert "Verdicts at a glance" in capsys.readouterr().err


def test_a_folder_without_sample_names_takes_the_given_one(tmp_path):
    ref = folder(tmp_path, "ref", {("sample3", 0.0): {"peak": [1.0, 2.0, 3.0]}})
    d = tmp_path / "one"
    d.mkdir()
    pd.DataFrame({"case": ["mur0", "mur0-rep2"], "rolling_friction": [0.0, 0.0],
                  "replicate": [1, 2], "seed": [1, 2], "peak": [2.0, 3.0]}).to_csv(
        d / "summary.csv", index=False)
    assert sc.main([str(ref), str(d), "--metrics", "peak"]) == 2  # no cell in common
    assert sc.main([str(ref), str(d), "--metrics", "peak", "--sample", "sample3"]) == 0
