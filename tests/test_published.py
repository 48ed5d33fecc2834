"""The published reports under reports/ are those of the current code and scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tt1d_ctrl.scenario import load_scenario
from tt1d_ctrl.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent


@pytest.mark.parametrize("name", ["paper_ib", "paper_pb"])
def test_published_run_is_fresh(name):
    # Runs are deterministic (seeded), so a fresh run's summary must equal the
    # published one exactly; if not, regenerate with `tt1d report --publish`.
    published = json.loads(
        (ROOT / "reports" / name / "run" / "summary.json").read_text()
    )
    fresh = simulate(load_scenario(ROOT / "sims" / f"{name}.toml")).summary
    fresh = json.loads(json.dumps(fresh))  # the same float formatting as the file
    assert fresh == published, "stale report: run `tt1d report --publish` and commit"
