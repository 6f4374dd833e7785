"""Sweeps on local processes and on a real Dask cluster: the same rows wherever they ran, and
a worker that dies mid-sweep loses nothing."""

import json
import re
import signal
import threading
import time

import numpy as np
import pyarrow.parquet as pq
import pytest

import pneumarm
from pneumarm import sweep
from pneumarm.experiments import robustness


def _table(folder):
    return pq.read_table(folder / "robustness.parquet").to_pydict()


def test_a_sweep_on_dask_equals_the_local_sweep(desc, dask_scheduler, tmp_path):
    local = robustness.run(desc, ["pid"], 2, 0.2, tmp_path / "local", plant="decoupled", workers=1,
                           progress=False)
    remote = robustness.run(desc, ["pid"], 2, 0.2, tmp_path / "dask", plant="decoupled",
                            scheduler=dask_scheduler, progress=False)
    assert _table(tmp_path / "dask") == _table(tmp_path / "local")
    assert remote["controllers"] == local["controllers"] and remote["samples_finished"] == 2


def test_a_dask_worker_killed_mid_sweep_loses_no_result(desc, tmp_path):
    from distributed import Client
    from servers import dask_cluster

    with dask_cluster(2) as cluster:
        victim = cluster.workers["worker-0"]
        killed = {}
        watching = threading.Event()

        def kill_when_busy():
            with Client(cluster.address) as client:
                names = {a: w["name"] for a, w in client.scheduler_info()["workers"].items()}
                watching.set()   # the sweep starts only now: a slow connect cannot miss it
                deadline = time.monotonic() + 120
                while time.monotonic() < deadline:
                    busy = [names.get(a) for a, keys in client.processing().items() if keys]
                    if "worker-0" in busy:
                        victim.send_signal(signal.SIGKILL)
                        killed["busy"] = True
                        return
                    time.sleep(0.01)

        thread = threading.Thread(target=kill_when_busy)
        thread.start()
        assert watching.wait(120)
        # Eight samples of about half a second each: with four, a quiet machine's sweep once ended
        # before the 50 ms poll saw worker-0 busy (a fresh-clone CI run).
        summary = robustness.run(desc, ["npsmc"], 8, 0.2, tmp_path, plant="mujoco", scheduler=cluster.address,
                                 progress=False)
        thread.join()
    assert killed == {"busy": True} and victim.wait(timeout=10) == -signal.SIGKILL
    assert summary["samples_finished"] == 8 and not summary["interrupted"]
    assert sorted(_table(tmp_path)["sample"]) == list(range(8))


def test_an_unreachable_scheduler_is_one_clear_error(desc, tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "CONNECT_TIMEOUT", "1s")
    with pytest.raises(ValueError, match="--scheduler 'tcp://127.0.0.1:9': cannot connect"):
        robustness.run(desc, ["pid"], 1, 0.2, tmp_path, plant="decoupled", scheduler="tcp://127.0.0.1:9",
                       progress=False)


def test_workers_of_another_version_are_refused_before_any_work(desc, dask_scheduler, tmp_path, monkeypatch):
    monkeypatch.setattr(sweep, "_version", lambda: "0.0.0-not-the-workers")
    with pytest.raises(ValueError, match=f"runs pneumarm {re.escape(pneumarm.__version__)}.*this process pneumarm "
                                         "0.0.0-not-the-workers"):
        robustness.run(desc, ["pid"], 1, 0.2, tmp_path, plant="decoupled", scheduler=dask_scheduler, progress=False)
    assert not (tmp_path / "robustness.json").exists()


def test_the_scorecard_on_dask_equals_the_local_one(desc, dask_scheduler, tmp_path):
    from pneumarm.experiments import evaluate
    cases = ["step_15/nominal", "step_15/friction_2"]
    local = evaluate.run(desc, ["pid"], tmp_path / "local", cases=cases, workers=1, progress=False)
    remote = evaluate.run(desc, ["pid"], tmp_path / "dask", cases=cases, scheduler=dask_scheduler, progress=False)
    rows = [pq.read_table(tmp_path / d / "evaluate.parquet").to_pydict() for d in ("local", "dask")]
    assert rows[0].keys() == rows[1].keys() and len(rows[0]["case"]) == 2
    for column in rows[0]:   # equal to the bit, NaN (a metric of an unstable run) included
        np.testing.assert_array_equal(np.array(rows[0][column]), np.array(rows[1][column]), err_msg=column)
    assert json.dumps(remote["summary"], sort_keys=True) == json.dumps(local["summary"], sort_keys=True)
