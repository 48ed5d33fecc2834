"""A campaign on a Dask cluster (the [dask] extra) equals the same campaign run here."""

from __future__ import annotations

from pathlib import Path

import pytest
from dask.distributed import LocalCluster  # the [dask] extra, which [test] includes

from tt1d_ctrl.campaigns.campaign import _batches, load_sweep, plan_runs, run_campaign

SIMS = Path(__file__).resolve().parent.parent / "sims"


@pytest.fixture(scope="module")
def cluster():
    """Two worker processes on loopback, one thread each."""
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
        dashboard_address=None,
    ) as c:  # fmt: skip
        yield c


def test_a_campaign_on_a_local_cluster_equals_the_local_run(cluster):
    sc, spec = load_sweep(SIMS / "sweep_ib.toml")
    planned = plan_runs(sc, spec, 12, seed=5)
    local = run_campaign(sc, planned, workers=1)
    done: list[int] = []
    remote = run_campaign(
        sc, planned, scheduler=cluster.scheduler_address, progress=done.append
    )
    assert remote == local  # seeded runs: the same results, in plan order
    assert sum(done) == 12 and len(done) < 12  # batches came back, not single runs


def test_batches_keep_the_plan_in_order():
    plan = [{"seed": i} for i in range(10)]
    parts = _batches(plan, 4)
    assert [r for b in parts for r in b] == plan
    assert len(parts) == 4 and max(len(b) for b in parts) == 3
    assert _batches([], 3) == []
