"""The generated series tables (src/softrigid/se3/_series.py) are what tools/gen_series.py writes."""

import ast
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
SERIES = ROOT / "src" / "softrigid" / "se3" / "_series.py"
GENERATOR = ROOT / "tools" / "gen_series.py"


def tables(text: str) -> dict:
    """The ``NAME = (...)`` tuples of a module's text, read without importing it."""
    out = {}
    for node in ast.parse(text).body:
        if isinstance(node, ast.Assign) and len(node.targets) == 1 and isinstance(node.targets[0], ast.Name):
            out[node.targets[0].id] = ast.literal_eval(node.value)
    return out


def test_series_file_is_the_generators_output():
    pytest.importorskip("sympy")
    generated = subprocess.run([sys.executable, str(GENERATOR)], capture_output=True, text=True, check=True,
                               timeout=300).stdout
    # the same numbers first (a clearer failure), then the same text: regenerate with
    #   python tools/gen_series.py > src/softrigid/se3/_series.py
    ours, theirs = tables(SERIES.read_text()), tables(generated)
    assert ours.keys() == theirs.keys()
    for name in ours:
        assert len(ours[name]) == len(theirs[name]), name
        np.testing.assert_allclose(ours[name], theirs[name], rtol=1e-16, atol=0, err_msg=name)
    assert SERIES.read_text() == generated


def test_series_tables_have_the_leading_terms():
    # Independent check of the generated tables' first coefficients, by hand:
    # (1-cos t)/t^2 = 1/2 - t^2/24 + ..., f_1 = 1/2 - t^4/720, f_4 = 1/120 - t^2/2520.
    t = tables(SERIES.read_text())
    assert t["_EXP2"][:2] == (0.5, -1 / 24)
    assert np.isclose(t["_T1"][2], -1 / 720) and t["_T1"][1] == 0.0
    assert np.isclose(t["_T4"][0], 1 / 120) and np.isclose(t["_T4"][1], -1 / 2520)
