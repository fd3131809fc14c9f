import os

import pytest

from fleetwear.presets import load_preset

# `make test` runs two pytest-xdist workers with `--dist loadgroup` (Makefile): every module is
# its own group (its module fixtures run once, as with loadfile), except the modules below,
# which read the same trajectory tables and so share a group: they run one after the other on
# one worker, the first builds the tables into the shared cache (table_cache) and the next reads
# them. On two workers both would build them at once.
SHARED_TABLES = {
    "test_api": "crh3-tables",        # crh3-fleet's new wheels' 2-step tables: the docs example, the CLI run,
    "test_bench": "crh3-tables",      # the quick bench's fleet_life child (the docs' fleet)
    "test_decide": "shard-tables",    # fleet_cases.SHARD_TOML's 4-step tables (24 nodes shared)
    "test_faults": "shard-tables",
}

# The groups that take longest, first (their seconds under `make test` here, measured with
# --durations; the fuzz test's as it is sized): a worker takes the next group when it is nearly
# done, so a long one left for last would run alone while the other worker idles. The rest
# follow in file order.
LONGEST_FIRST = ("crh3-tables",              # 80 s
                 "test_growth",              # 75
                 "shard-tables",             # 55
                 "test_data_safety", "test_scale_out", "test_fleet_run", "test_report_actions",   # 30-40
                 "test_wear", "test_install", "test_measured", "test_engine",                    # 20-25
                 "test_frozen_rows", "test_loop_gain", "test_audit", "test_reduced",             # 12-14
                 "test_dynamics_analyses", "test_fuzz", "test_other_readers")                   # 10-11


def pytest_collection_modifyitems(config, items):
    """Under ``--dist loadgroup``: each test's group (SHARED_TABLES, else its module), the
    longest groups first (LONGEST_FIRST); a module's own order is kept."""
    if not config.getoption("loadgroup", default=False):
        return
    groups = {}
    for item in items:
        marks = [m.args[0] if m.args else m.kwargs.get("name") for m in item.iter_markers("xdist_group")]
        if marks:
            groups[item] = marks[0]
            continue
        groups[item] = SHARED_TABLES.get(item.path.stem, item.path.stem)
        item.add_marker(pytest.mark.xdist_group(groups[item]))
    rank = {g: i for i, g in enumerate(LONGEST_FIRST)}
    items.sort(key=lambda it: rank.get(groups[it], len(rank)))


@pytest.fixture(scope="session", autouse=True)
def table_cache(tmp_path_factory):
    """One cache of trajectory tables and reduced-model cells for the session (for all its
    pytest-xdist workers), not the user's (``$FLEETWEAR_CACHE``): runs of one lattice share their
    tables, subprocesses inherit it."""
    old = os.environ.get("FLEETWEAR_CACHE")
    if os.environ.get("PYTEST_XDIST_WORKER"):
        # one cache for all of make test's workers (their basetemps share a parent); writes are atomic
        shared = tmp_path_factory.getbasetemp().parent / "fleetwear-cache"
        shared.mkdir(exist_ok=True)
        os.environ["FLEETWEAR_CACHE"] = str(shared)
    else:
        os.environ["FLEETWEAR_CACHE"] = str(tmp_path_factory.mktemp("fleetwear-cache"))
    yield os.environ["FLEETWEAR_CACHE"]
    if old is None:
        os.environ.pop("FLEETWEAR_CACHE", None)
    else:
        os.environ["FLEETWEAR_CACHE"] = old


TEST_THREADS = 2
"""The test session's Taichi threads: docs/api.md's ``fleetwear.init(threads=2)`` and the shipped
configs' ``threads = 2`` (fewer where the host has fewer CPUs, as for a user)."""


@pytest.fixture(scope="session", autouse=True)
def taichi_initialised():
    """Initialise Taichi once for the session, as an entry point does: the engine classes never
    initialise it themselves. Threads: ``TEST_THREADS``, whatever the host's cores or
    ``$FLEETWEAR_THREADS``, so that no test depends on them (docs/api.md's example asks for 2:
    with all of a 16-core host's it would raise). Tests that need another thread count, or Taichi
    not initialised, run a subprocess with its own environment; this fixture does not reach into it."""
    from fleetwear import taichi_runtime
    taichi_runtime.init(TEST_THREADS)


@pytest.fixture(scope="session")
def literal():
    return load_preset("dong-cao-2022")


@pytest.fixture(scope="session")
def calibrated():
    return load_preset("dong-cao-2022-calibrated")
