"""scripts/readings.py on synthetic committed-style folders (summary.csv only): the sources of a
reading (joined folders, a folder's sample, conditions on dimensions, the mu_r grid), the relative
density from the limits against its formula, a claim's verdict per reading, the coordination
table's paired change, and the refusals (exit code 2)."""
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import readings as rd  # noqa: E402


def folder(root, name, rows, dims=("sample", "rolling_friction")):
    d = Path(root) / name
    d.mkdir()
    cols = ["case", *dims, "replicate", "seed"]
    df = pd.DataFrame(rows)
    df[cols + [c for c in df.columns if c not in cols]].to_csv(d / "summary.csv", index=False)
    return d


def cases(sample, mus, seeds, peak, porosity, z0=2.8, z1=2.9, extra=None):
    rows = []
    for mu in mus:
        for s in seeds:
            row = {"case": f"{sample}-mur{mu:g}" + (f"-rep{s}" if s > 1 else ""),
                   "sample": sample, "rolling_friction": mu, "replicate": s, "seed": s,
                   "peak_shear_stress_kPa": peak(mu, s), "porosity_consolidated": porosity + 1e-4 * s,
                   "coordination_initial": z0 + 0.01 * s, "coordination_final": z1 + 0.012 * s,
                   "coordination_mech_initial": z0 + 0.5, "coordination_mech_final": z1 + 0.5}
            row.update(extra or {})
            rows.append(row)
    return rows


def limits(root, name, e_min, e_max):
    d = Path(root) / name
    d.mkdir()
    (d / "densities_summary.csv").write_text(
        f"procedure,friction,n,void_ratio_mean\ndensest,0,5,{e_min}\nloosest,1,5,{e_max}\n")
    return d


def test_readings_merge_filter_and_judge(tmp_path):
    up = lambda mu, s: 100 + 50 * mu + 0.3 * s  # noqa: E731 (grows with mu_r in every seed)
    a = folder(tmp_path, "a", cases("fine", [0.0, 0.2, 0.4], [1, 2, 3], up, 0.17) +
               cases("coarse", [0.0, 0.2, 0.4], [1, 2, 3], up, 0.18) +
               cases("sample3", [0.0, 0.4], [1, 2, 3], up, 0.15))
    s3 = folder(tmp_path, "s3", [{k: v for k, v in r.items() if k != "sample"}
                                 for r in cases("sample3", [0.0, 0.4], [1, 2, 3],
                                                lambda mu, s: 90 + 40 * mu + 0.2 * s, 0.148)],
                dims=("rolling_friction",))
    lf = limits(tmp_path, "lf", 0.19, 0.26)
    out = tmp_path / "out"
    code = rd.main(["--reading", f"a={a}@sample=fine|coarse+{s3}#sample3",
                    "--limits", f"fine={lf}", "--mu", "0,0.4", "--out", str(out)])
    assert code == 0
    merged = pd.read_csv(out / "a" / "summary.csv")
    # fine and coarse from a (sample 3 of a left out), sample 3 from s3; mu_r 0.2 dropped.
    assert sorted(merged.groupby("sample").size().items()) == [("coarse", 6), ("fine", 6),
                                                                ("sample3", 6)]
    assert set(merged.rolling_friction) == {0.0, 0.4}
    assert (merged[merged["sample"] == "sample3"].peak_shear_stress_kPa < 110).all()
    # Dr = (e_max - e) / (e_max - e_min), e = n / (1 - n), where the limits are given.
    f = merged[merged["sample"] == "fine"]
    e = f.porosity_consolidated / (1 - f.porosity_consolidated)
    assert np.allclose(f.relative_density_consolidated, (0.26 - e) / (0.26 - 0.19), rtol=1e-12)
    assert merged[merged["sample"] == "coarse"].relative_density_consolidated.isna().all()
    table = pd.read_csv(out / "readings.csv")
    c11 = table[(table.reading == "a") & (table.claim == "C1.1")].iloc[0]
    assert c11.verdict == "reproduced"
    text = (out / "readings.md").read_text()
    assert "| C1.1 | The peak shear stress grows with mu_r | reproduced |" in text
    # The coordination at mu_r 0: final - initial per case = 0.1 + 0.002 s, s = 1..3.
    assert "| a | fine | 3 | 0.78 | 2.82 -> 2.92: +0.104 [+0.099, +0.109]" in text


def test_readings_refuse_bad_input(tmp_path, capsys):
    up = lambda mu, s: 100 + 50 * mu + s  # noqa: E731
    s3 = folder(tmp_path, "s3", [{k: v for k, v in r.items() if k != "sample"}
                                 for r in cases("sample3", [0.0, 0.4], [1, 2], up, 0.15)],
                dims=("rolling_friction",))
    out = str(tmp_path / "out")
    assert rd.main(["--reading", f"x={s3}", "--out", out]) == 2
    assert "no sample dimension" in capsys.readouterr().err
    assert rd.main(["--reading", f"x={tmp_path / 'none'}", "--out", out]) == 2
    assert "no such results folder" in capsys.readouterr().err
    assert rd.main(["--reading", f"x={s3}#sample3@normal_stress=1", "--out", out]) == 2
    assert "no dimension normal_stress" in capsys.readouterr().err
    assert rd.main(["--reading", f"x={s3}#sample3", "--mu", "0.3", "--out", out]) == 2
    assert "no done case" in capsys.readouterr().err
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "densities_summary.csv").write_text("procedure,void_ratio_mean\ndensest,0.3\n")
    assert rd.main(["--reading", f"x={s3}#sample3", "--limits", f"sample3={bad}",
                    "--out", out]) == 2
    assert "0 < e_min < e_max" in capsys.readouterr().err
    assert not Path(out).exists()
    with pytest.raises(SystemExit):
        rd.main(["--out", out])  # --reading is required


def test_paper_report_gains_one_section_on_its_contradicted_claims(tmp_path):
    up = lambda mu, s: 100 + 50 * mu + 0.3 * s  # noqa: E731
    a = folder(tmp_path, "a", cases("fine", [0.0, 0.4], [1, 2, 3], up, 0.17) +
               cases("coarse", [0.0, 0.4], [1, 2, 3], up, 0.18))
    report = tmp_path / "REPORT.md"
    report.write_text("# Report\n\n### Verdicts at a glance\n\n| claim |  | verdict | numbers |\n"
                      "|---|---|---|---|\n| C1.1 | The peak grows | reproduced | x |\n"
                      "| C2.4 | Coarse sand is stronger than fine sand | contradicted | y |\n\n"
                      "### Abstract\n\n## Notes on the data\n\n- a note\n")
    args = ["--reading", f"r1={a}", "--out", str(tmp_path / "out"), "--paper-report", str(report)]
    assert rd.main(args) == 0
    assert rd.main(args) == 0  # again: the section is replaced, not added twice
    text = report.read_text()
    assert text.count(rd.MARK_BEGIN) == 1 and text.count(rd.MARK_END) == 1
    assert text.index(rd.MARK_END) < text.index("## Notes on the data")
    assert "- **C2.4** (Coarse sand is stronger than fine sand):" in text
    assert "**C1.1**" not in text
    # Equal strengths here: the claim is not resolved under r1.
    assert "  - r1: not resolved (" in text


def test_questionable_cases_are_left_out_and_named(tmp_path):
    up = lambda mu, s: 100 + 50 * mu + 0.3 * s  # noqa: E731
    rows = cases("fine", [0.0, 0.4], [1, 2, 3], up, 0.17)
    for r in rows:
        r["questionable"] = r["case"] == "fine-mur0.4-rep2"
    a = folder(tmp_path, "a", rows)
    out = tmp_path / "out"
    assert rd.main(["--reading", f"a={a}", "--out", str(out)]) == 0
    merged = pd.read_csv(out / "a" / "summary.csv")
    assert len(merged) == 5 and "s1-fine-mur0.4-rep2" not in set(merged.case)
    assert "(5 cases; 1 questionable left out: fine-mur0.4-rep2)" in (out / "readings.md").read_text()
