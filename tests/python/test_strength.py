"""scripts/strength.py: the report's lines on shears to the critical state (which cases of each
group reached it), from envelope.csv and envelope_points.csv as `dem study collect` writes them."""
import io
import sys
from pathlib import Path

import pandas as pd

HERE = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(HERE / "scripts"))
import strength  # noqa: E402


def test_critical_state_lines_name_the_cases_at_the_cap():
    env = pd.DataFrame({"group": ["coarse-mur0", "coarse-mur0.4"],
                        "critical_state_cases": [3, 3], "critical_state_reached": [3, 2]})
    # As pandas reads envelope_points.csv: "true"/"false" become booleans.
    pts = pd.read_csv(io.StringIO(
        "group,case,critical_state_reached\n"
        "coarse-mur0,a,true\ncoarse-mur0,b,true\ncoarse-mur0,c,true\n"
        "coarse-mur0.4,d,true\ncoarse-mur0.4,e,false\ncoarse-mur0.4,f,true\n"))
    lines = strength.critical_state_lines(env, pts)
    assert "| coarse-mur0 | 3 of 3 | - |" in lines
    assert "| coarse-mur0.4 | 2 of 3 | e |" in lines
    assert any("phi_cs" in line for line in lines)


def test_no_lines_for_shears_to_a_displacement():
    env = pd.DataFrame({"group": ["coarse-mur0"], "critical_state_cases": [0],
                        "critical_state_reached": [0]})
    assert strength.critical_state_lines(env, None) == []
    # envelope.csv of a build before the columns.
    assert strength.critical_state_lines(pd.DataFrame({"group": ["g"]}), None) == []


def test_the_missed_column_names_questionable_cases_left_out_of_the_points():
    # A shear at the cap is questionable: not in envelope_points.csv, named in envelope.csv.
    env = pd.DataFrame({"group": ["coarse-mur0"], "critical_state_cases": [3],
                        "critical_state_reached": [2], "critical_state_missed": ["x-rep3"]})
    pts = pd.DataFrame({"group": ["coarse-mur0"] * 2, "case": ["x", "x-rep2"],
                        "critical_state_reached": [True, True]})
    assert "| coarse-mur0 | 2 of 3 | x-rep3 |" in strength.critical_state_lines(env, pts)
