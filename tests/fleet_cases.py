"""Helpers shared by the scale-out and fault tests: a tiny two-route fleet and a
row-for-row comparison of run directories."""
import textwrap

import numpy as np
import pyarrow as pa

from fleetwear.io.parquet import read_table

# 16 wheels in 2 trainsets of 8, on two routes (one with two cruise speeds), 4 steps,
# a checkpoint every step; a shard size of 3 or 5 splits the trainsets across shards
SHARD_TOML = textwrap.dedent("""\
    name = "shards"
    description = "scale-out test fleet"

    [fleet]
    wheels = 16
    cars_per_trainset = 2
    wheels_per_car = 4
    scrap_diameter_mm = 830.0
    initial_diameter_mm = {dist = "choice", values = [834.0, 875.0, 915.0], shares = [0.25, 0.5, 0.25]}

    [operation]
    route_shares = {a = 0.5, b = 0.5}

    [operation.routes.a]
    speeds_kmh = [300.0, 280.0]
    shares = [0.5, 0.5]

    [operation.routes.b]
    speeds_kmh = [250.0]

    [maintenance]
    interval_km = 20000.0
    cut_margin_mm = 2.5

    [run]
    horizon_km = 40000.0
    step_km = 10000.0
    window_revolutions = 3
    seed = 11
    threads = 1
    checkpoint_every = 1

    [assumptions]
    "maintenance.interval_km" = "test value"
    """)
N_WHEELS, N_STEPS = 16, 4

# The equality fleet of issue 22 item 1: 21 wheels (trainsets of 8, 8 and 5) over 20 steps of
# 1,000 km, reprofiled every 5,000 km, so that every step of a wheel's life is crossed (growth,
# reprofiling, replacement at scrap); shards of 7 split every trainset but the last. No cycle
# outlasts the 5,000 km interval, so trajectory tables of 6,000 km hold every cycle (the default,
# the horizon, gives the same rows from tables 3.3 times as long, and took 3 times as long to build)
EQUALITY_WHEELS, EQUALITY_STEPS = 21, 20
EQUALITY_TOML = (SHARD_TOML.replace("wheels = 16", f"wheels = {EQUALITY_WHEELS}")
                 .replace("horizon_km = 40000.0", f"horizon_km = {EQUALITY_STEPS * 1000}.0")
                 .replace("step_km = 10000.0", "step_km = 1000.0")
                 .replace("interval_km = 20000.0", "interval_km = 5000.0")
                 + "\n[physics.tables]\nlength_km = 6000.0\n")
assert all(k in EQUALITY_TOML for k in ("wheels = 21", "horizon_km = 20000.0", "step_km = 1000.0",
                                        "interval_km = 5000.0", "length_km = 6000.0"))
TABLES = ("lifecycle", "events", "profiles")


def sorted_table(run_dir, name) -> pa.Table:
    """A run's table sorted by (wheel_id, step), without file metadata."""
    t = read_table(run_dir / f"{name}.parquet")
    t = t.replace_schema_metadata(None)
    return t.sort_by([("wheel_id", "ascending"), ("step", "ascending")])


def assert_same_rows(a, b, tables=TABLES, wheels=None):
    """The tables of run directories ``a`` and ``b`` hold the same rows, value for value
    (NaN equal to NaN), once sorted by (wheel_id, step); only ``wheels`` if given."""
    for name in tables:
        ta, tb = sorted_table(a, name), sorted_table(b, name)
        if wheels is not None:
            import pyarrow.compute as pc
            keep = pa.array(np.asarray(wheels, dtype=np.int32))
            ta = ta.filter(pc.is_in(ta["wheel_id"], value_set=keep))
            tb = tb.filter(pc.is_in(tb["wheel_id"], value_set=keep))
        assert ta.num_rows > 0 and ta.num_rows == tb.num_rows, (name, ta.num_rows, tb.num_rows)
        assert ta.schema.equals(tb.schema), name
        for col in ta.column_names:
            x, y = ta[col].combine_chunks(), tb[col].combine_chunks()
            if pa.types.is_dictionary(x.type):
                x, y = x.dictionary.take(x.indices), y.dictionary.take(y.indices)
            if pa.types.is_fixed_size_list(x.type):
                x, y = x.flatten(), y.flatten()
            x, y = x.to_numpy(zero_copy_only=False), y.to_numpy(zero_copy_only=False)
            assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f"), f"{name}.{col}"
