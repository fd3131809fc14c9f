"""Sharded and distributed fleet runs (docs/scale-out.md): the rows do not depend on the
shard size or the number of Dask workers, value for value over 20 steps (issue 22 item 1),
and a run survives a lost worker."""
import os
import time

import numpy as np
import pytest
from fleet_cases import EQUALITY_STEPS, EQUALITY_TOML, EQUALITY_WHEELS, assert_same_rows, sorted_table

from fleetwear.fleet import parse_config
from fleetwear.fleet.run import hooks
from fleetwear.fleet.run import shards as sh
from fleetwear.fleet.run import simulate as sim

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs", "ignore::DeprecationWarning")


@pytest.fixture(scope="module")
def cfg():
    return parse_config(EQUALITY_TOML, name="shards")


@pytest.fixture(scope="module")
def reference(cfg, tmp_path_factory):
    """One process, one shard (a shard size of 64 holds the whole fleet)."""
    out = tmp_path_factory.mktemp("scale") / "one"
    s = sim.run_fleet(cfg.with_overrides(shard_wheels=64), out, progress=False).summary
    assert s["shards"] == 1 and s["shard_wheels"] == EQUALITY_WHEELS
    # the 20 steps cross reprofiling and replacement, not only growth
    assert s["events"]["reprofile"] > 0 and s["events"]["replace"] > 0, s["events"]
    return out


@pytest.fixture(scope="module")
def client():
    """A LocalCluster of one worker process (scaled to two by the test that needs it)."""
    pytest.importorskip("distributed")
    from fleetwear.fleet.run.distributed import connect
    with connect(workers=1) as c:
        yield c


def test_a_local_cluster_is_quiet_when_the_dashboard_port_is_taken():
    """Two runs with --workers at once (two make-test workers did it): the second cluster's
    scheduler found 8787 taken and distributed warned, a second line on a run's stderr."""
    pytest.importorskip("distributed")
    import socket
    import warnings

    from fleetwear.fleet.run.distributed import connect
    with socket.socket() as taken:
        try:
            taken.bind(("127.0.0.1", 8787))
        except OSError:
            pass                                   # taken already: the case itself
        taken.listen()
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            with connect(workers=1) as c:
                assert c.submit(sum, [1, 2]).result(timeout=60) == 3
                http = c.cluster.scheduler.http_server
                assert http.address == "127.0.0.1" and http.port != 8787


def test_a_local_cluster_has_at_most_a_worker_per_cpu():
    """fleetwear.optimise(..., workers=99999) once started a cluster that never came up (issue 31)."""
    pytest.importorskip("distributed")
    from fleetwear.errors import UserInputError
    from fleetwear.fleet.run.distributed import connect
    for bad in (0, -1, 1.5, True, (os.cpu_count() or 1) + 1, 99999):
        with pytest.raises(UserInputError, match="^workers: got"):
            with connect(workers=bad):
                pass


def test_shard_layout():
    layout = sh.shard_layout(16, 5)
    assert [(s.index, s.first_wheel, s.n_wheels) for s in layout] == [(0, 0, 5), (1, 5, 5), (2, 10, 5),
                                                                      (3, 15, 1)]
    assert np.array_equal(np.concatenate([s.wheel_id for s in layout]), np.arange(16))


def test_shards_of_seven_give_identical_rows(cfg, reference, tmp_path):
    out = tmp_path / "s7"
    s = sim.run_fleet(cfg.with_overrides(shard_wheels=7), out, progress=False).summary
    assert s["shards"] == 3
    assert len(list((out / "lifecycle.parquet").iterdir())) == s["shards"]
    # a part per shard and checkpoint interval (checkpoint_every = 1)
    assert len(list((out / "lifecycle.parquet" / "shard=0").iterdir())) == EQUALITY_STEPS
    assert_same_rows(reference, out)
    assert sorted_table(reference, "lifecycle").num_rows == EQUALITY_WHEELS * EQUALITY_STEPS


def test_one_two_and_three_workers_give_identical_rows(cfg, reference, client, tmp_path):
    runs = []
    for workers, size in ((1, 64), (2, 7), (3, None)):
        client.cluster.scale(workers)
        client.wait_for_workers(workers, timeout=120)
        out = tmp_path / f"w{workers}"
        over = cfg if size is None else cfg.with_overrides(shard_wheels=size)
        runs.append(sim.run_fleet(over, out, progress=False, client=client).summary["shards"])
        assert_same_rows(reference, out)
    # without --shard-wheels the fleet is spread over the workers: one shard each
    assert runs == [1, 3, 3] and sh.shard_size(cfg, client) == EQUALITY_WHEELS // 3


def test_a_dask_run_audits_on_its_cluster_as_it_would_alone(client):
    """The audit's closed loop is a task of the run's cluster (issue 30): the same figures as the
    audit of the same run in one process."""
    from test_trajectories import TINY_TOML
    cfg = parse_config(TINY_TOML, name="tiny-tables").with_overrides(wheels=4, horizon_km=30_000.0)
    alone = sim.run_fleet(cfg, progress=False, audit_wheels=2).summary["audit"]
    on_cluster = sim.run_fleet(cfg, progress=False, client=client, audit_wheels=2).summary["audit"]
    strip = lambda d: {k: v for k, v in d.items() if k not in ("wall_s", "computed")}     # noqa: E731
    assert strip(on_cluster) == strip(alone) and len(alone["wheel_ids"]) == 2
    assert (alone["computed"], on_cluster["computed"]) == ("process", "cluster")


def test_lost_worker_retries_the_shard_from_its_checkpoint(cfg, reference, client, tmp_path):
    client.cluster.scale(2)
    client.wait_for_workers(2, timeout=120)
    # scaling down from the 3 workers of the test before: wait until the third has gone, or a
    # broadcast may reach it while it closes (CommClosedError)
    t_end = time.monotonic() + 120
    while len(client.scheduler_info()["workers"]) != 2 and time.monotonic() < t_end:
        time.sleep(0.1)
    assert len(client.scheduler_info()["workers"]) == 2
    before = set(client.run(os.getpid).values())
    # the worker that runs shard 1 SIGKILLs itself once that shard has committed step 1
    # (exec of a string: a function of this module would not unpickle on the workers)
    client.run(exec, f"import os; os.environ[{hooks.KILL_ENV!r}] = '1:2'")
    try:
        out = tmp_path / "lost"
        s = sim.run_fleet(cfg.with_overrides(shard_wheels=7), out, progress=False,
                          client=client).summary
    finally:
        client.run(exec, f"import os; os.environ.pop({hooks.KILL_ENV!r}, None)")
    after = set(client.run(os.getpid).values())
    assert before - after, "no worker process was lost"
    assert s["shards"] == 3
    # shard 1 was retried from its checkpoint (next step 2), not from the start
    assert s["shard_steps_run"] == [EQUALITY_STEPS, EQUALITY_STEPS - 2, EQUALITY_STEPS]
    assert_same_rows(reference, out)       # no row lost, none duplicated, the same values


@pytest.mark.slow   # 13 s; one JSON object on stdout is also asserted without workers (tests/test_cli_noise.py)
def test_json_stdout_stays_one_object_with_workers(tmp_path):
    # local workers share the CLI's stdout: their Taichi banners must not land in the JSON
    import json
    import subprocess
    import sys
    pytest.importorskip("distributed")
    cfg_file = tmp_path / "tiny.toml"
    cfg_file.write_text(SHARD_TOML)
    out = subprocess.run([sys.executable, "-m", "fleetwear", "run", str(cfg_file), "--out", str(tmp_path / "run"),
                          "--workers", "1", "--wheels", "4", "--horizon-km", "10000", "--no-progress", "--json"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr[-2000:]
    summary = json.loads(out.stdout)
    assert summary["wheels"] == 4 and summary["steps"] == 1

