"""The published reports under reports/ are those of the current code and scenarios."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tt1d_ctrl.sim.scenario_io import load_scenario
from tt1d_ctrl.sim.simulation import simulate

ROOT = Path(__file__).resolve().parent.parent


def _flat(d: dict, prefix: str = "") -> dict:
    """Nested summary -> {"a.b[0]": leaf}, for a comparison that names the key."""
    out: dict = {}
    for k, v in d.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out |= _flat(v, key + ".")
        elif isinstance(v, list):
            out |= {f"{key}[{i}]": x for i, x in enumerate(v)}
        else:
            out[key] = v
    return out


@pytest.mark.parametrize("name", ["paper_ib", "ib_polar", "paper_pb"])
def test_published_run_is_fresh(name):
    # Runs are deterministic (seeded), so a fresh run's summary must equal the
    # published one; if not, regenerate with `tt1d report --publish`. Floats agree to
    # rel 1e-9: a refactor that reorders arithmetic moves them by ~1e-15 (measured
    # after the fixed-views estimator: final pose 2e-15 m), a change of the law, the
    # scenario or the estimator by far more than 1e-9.
    published = json.loads(
        (ROOT / "reports" / name / "run" / "summary.json").read_text()
    )
    fresh = simulate(load_scenario(ROOT / "sims" / f"{name}.toml")).summary
    fresh = json.loads(json.dumps(fresh))  # the same float formatting as the file
    fresh, published = _flat(fresh), _flat(published)
    assert fresh.keys() == published.keys(), "stale report: its keys changed"
    stale = {
        k: (published[k], v)
        for k, v in fresh.items()
        if v
        != (
            pytest.approx(published[k], rel=1e-9, abs=1e-12)
            if isinstance(v, float)
            else published[k]
        )
    }
    assert not stale, (
        f"stale report (published, fresh): {stale}; run `tt1d report --publish`"
    )
