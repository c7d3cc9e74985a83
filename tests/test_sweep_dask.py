"""A small sweep through a Dask distributed cluster (LocalCluster: 2 worker processes on
127.0.0.1), with the same checks as the local-process sweep."""

from __future__ import annotations

import os
from pathlib import Path

import distributed
import pytest

from cranefmu import sweep as sw
from test_sweep import check_small_sweep, small_sweep  # tests/ is on sys.path under pytest


@pytest.mark.slow
def test_small_sweep_on_a_dask_local_cluster(tmp_path: Path,
                                             fmu_paths: dict[str, Path]) -> None:
    spec = small_sweep(tmp_path, fmu_paths["Drive"])
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  host="127.0.0.1", dashboard_address=None,
                                  worker_dashboard_address=None) as cluster:
        outcome = sw.run_sweep(spec, tmp_path / "out", scheduler=cluster.scheduler_address,
                               progress=False)
        with distributed.Client(cluster) as client:
            worker_pids = set(client.run(os.getpid).values())
    check_small_sweep(outcome)
    assert len(outcome.ran) == 6
    assert {r["pid"] for r in outcome.records.values()} <= worker_pids
