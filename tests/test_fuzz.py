"""Random mutations of the built-in designs (tools/fuzz_designs.py): each one loads to a
design error naming its field, or solves to a result that is converged and finite, or
not converged and says why. Never a traceback."""

import importlib.util
import sys
from pathlib import Path

import pytest

TOOL = Path(__file__).resolve().parents[1] / "tools" / "fuzz_designs.py"


@pytest.fixture(scope="module")
def fuzz():
    spec = importlib.util.spec_from_file_location("fuzz_designs", TOOL)
    module = importlib.util.module_from_spec(spec)
    sys.modules["fuzz_designs"] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def test_mutations_are_deterministic_and_varied(fuzz):
    a, b = fuzz.mutation(7, 42), fuzz.mutation(7, 42)
    assert a.text == b.text and a.changes == b.changes
    texts = {m.text for m in fuzz.mutations(50, seed=7)}
    assert len(texts) > 45
    # the TOML text is what is loaded: it is valid TOML and reads back to itself
    for m in fuzz.mutations(20, seed=7):
        assert fuzz.to_toml(fuzz.tomllib.loads(m.text)) == m.text


def test_300_mutations_give_no_traceback_and_no_converged_non_finite_result(fuzz):
    summary = fuzz.campaign(300, seed=2024)
    assert summary.total == 300
    assert not summary.failures, summary.report()
    # the campaign is not vacuous: many mutations reach the solver
    assert summary.counts["converged"] + summary.counts["not-converged"] >= 30, summary.report(False)
    assert summary.counts["design-error"] >= 100, summary.report(False)


def test_a_failure_is_classified_with_its_mutation(fuzz):
    from softrigid.errors import DesignError

    design = fuzz.base_designs()["paper_power"]
    broken = fuzz.Mutation(0, 0, "paper_power", ("fingers: as-scalar -> 1",), {**design, "fingers": 1})
    outcome = fuzz.run_one(broken)
    assert outcome.kind == "design-error" and outcome.detail.startswith("fingers: must be a non-empty array")
    assert fuzz._field_leads_into("links.phalanx.length", design)
    assert not fuzz._field_leads_into("links.phalanx.links.phalanx.length", design)
    assert issubclass(DesignError, ValueError)
