"""A run directory read by other tools (issue 13): duckdb and polars get integer shards,
nullable ``frequency_hz`` / ``dominant_order`` with NULL exactly where a wheel-step is not
self-excited (no NaN), and the column descriptions in the file metadata."""
import json
import math

import numpy as np
import pytest
from types import SimpleNamespace
from fleet_cases import N_STEPS, N_WHEELS, SHARD_TOML

import fleetwear
from fleetwear.fleet import parse_config
from fleetwear.fleet.run import hooks
from fleetwear.io.layout import dataset_files
from fleetwear.io.parquet import read_metadata, read_table
from fleetwear.io.schema import (COLUMNS_KEY, EVENTS_SCHEMA, LIFECYCLE_SCHEMA, PROFILES_SCHEMA,
                                 WHEELS_SCHEMA, column_descriptions)

duckdb = pytest.importorskip("duckdb")
pl = pytest.importorskip("polars")

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs", "ignore::DeprecationWarning")

DATASETS = ("lifecycle", "events", "profiles")
POISONED = 3
"""Wheel whose profile goes NaN at step 1 (a ``nonfinite`` wheel: never self-excited after)."""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """The scale-out test fleet, one wheel per shard (16 shards: shard=10 after shard=9), with
    a damping ratio scattered over the stability boundary so that some wheel-steps are not
    self-excited, and one wheel poisoned into ``nonfinite``. Its wheels start just reprofiled and
    are reprofiled every 20,000 km, so trajectory tables of 20,000 km hold every cycle (the
    default, the 40,000 km horizon, gives the same rows and takes half as long again to build)."""
    text = SHARD_TOML.replace(
        "scrap_diameter_mm = 830.0\n",
        'scrap_diameter_mm = 830.0\ndamping_ratio = {dist = "uniform", low = 0.05, high = 0.3}\n')
    text += "\n[physics.tables]\nlength_km = 20000.0\n"
    cfg = parse_config(text, name="shards").with_overrides(shard_wheels=1)

    def poison(step, wheel_id, profiles):
        if step == 1:
            profiles.deviation_m[wheel_id == POISONED, 7] = np.nan

    out = tmp_path_factory.mktemp("readers") / "run"
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(hooks, "STEP_HOOK", poison)
        # no report: it reads nothing these tests check, and the tables are what is tested
        fleetwear.run(cfg, out, progress=False, write_report=False)
    return out


def glob(run_dir, name):
    return f"{run_dir / (name + '.parquet')}/*/*.parquet"


@pytest.fixture(scope="module")
def db(run_dir):
    con = duckdb.connect()
    for name in DATASETS:
        con.execute(f"create view {name} as select * from "
                    f"read_parquet('{glob(run_dir, name)}', hive_partitioning = true)")
    con.execute(f"create view wheels as select * from read_parquet('{run_dir / 'wheels.parquet'}')")
    yield con
    con.close()


def rows(con, query) -> list[tuple]:
    return con.execute(query).fetchall()     # fetched to the end: the connection is free again


def duck_types(con, name) -> dict:
    return {row[0]: row[1] for row in rows(con, f"describe {name}")}


def one(con, query):
    return rows(con, query)[0][0]


def test_the_run_has_both_kinds_of_rows(db):
    (n, se), = rows(db, "select count(*), count(*) filter (where self_excited) from lifecycle")
    assert n == N_WHEELS * N_STEPS and 0 < se < n
    assert one(db, f"select count(*) from lifecycle where status = 'nonfinite' and wheel_id = {POISONED}") \
        == N_STEPS - 1


def test_duckdb_types(db):
    for name in DATASETS:
        assert duck_types(db, name)["shard"] == "BIGINT", name
    lc = duck_types(db, "lifecycle")
    assert lc["dominant_order"] == "SMALLINT" and lc["frequency_hz"] == "DOUBLE"
    assert lc["event"] == lc["status"] == "VARCHAR" and lc["order_levels_db"].startswith("FLOAT[")
    assert duck_types(db, "events")["reason"] == "VARCHAR"
    assert duck_types(db, "profiles")["deviation_um"].startswith("FLOAT[")
    assert "shard" not in duck_types(db, "wheels")      # a single file, not partitioned
    # the shard column is the shard: one wheel per shard, numbered like the wheels
    assert [r[0] for r in rows(db, "select distinct shard from lifecycle order by 1")] \
        == list(range(N_WHEELS))
    for name in DATASETS:
        assert one(db, f"select count(*) from {name} where shard <> wheel_id") == 0, name


def test_duckdb_nulls_exactly_where_not_self_excited(db):
    assert math.isfinite(one(db, "select max(frequency_hz) from lifecycle"))
    assert one(db, "select count(*) filter (where isnan(frequency_hz)) from lifecycle") == 0
    assert one(db, "select count(*) from lifecycle where (frequency_hz is null) <> (not self_excited)") == 0
    # dominant_order: null where not self-excited, and also where the wheel is uniform
    assert one(db, "select count(*) from lifecycle where dominant_order is not null and not self_excited") == 0
    assert one(db, f"select count(*) from lifecycle where status = 'nonfinite' and "
                   f"(frequency_hz is not null or dominant_order is not null)") == 0
    assert one(db, "select min(dominant_order) >= 10 and max(dominant_order) <= 40 from lifecycle")
    # the profile columns stay: a stable wheel still has a polygon
    assert one(db, "select count(*) from lifecycle where not self_excited and status = 'ok' "
                   "and polygon_amplitude_um is not null and not isnan(polygon_level_db)") > 0
    for name in ("events", "profiles", "wheels"):
        cols = list(duck_types(db, name))
        nulls = " + ".join(f"count(*) filter (where {c} is null)" for c in cols)
        assert one(db, f"select {nulls} from {name}") == 0, name


def test_duckdb_array_columns(db):
    assert one(db, "select min(len(order_levels_db)) = 40 and max(len(order_levels_db)) = 40 from lifecycle")
    assert one(db, "select min(len(deviation_um)) = 512 and max(len(deviation_um)) = 512 from profiles")


def test_wheels_load_matches_the_lifecycle_table(db):
    """``load_kn`` [kN] in both tables, the same draw (the config's ``fleet.load_n`` is in N)."""
    assert one(db, "select count(*) from lifecycle l join wheels w using (wheel_id) "
                   "where l.load_kn <> w.load_kn") == 0
    assert one(db, "select min(load_kn) > 50 and max(load_kn) < 120 from wheels")   # kN, not N


def described(run_dir, name, reader):
    path = run_dir / f"{name}.parquet"
    path = dataset_files(path)[0] if path.is_dir() else path
    return json.loads(reader(path))


def duck_columns_metadata(path):
    con = duckdb.connect()
    try:
        return one(con, f"select decode(value) from parquet_kv_metadata('{path}') "
                        f"where decode(key) = '{COLUMNS_KEY}'")
    finally:
        con.close()


@pytest.mark.parametrize("reader", [duck_columns_metadata,
                                    lambda p: pl.read_parquet_metadata(p)[COLUMNS_KEY]],
                         ids=["duckdb", "polars"])
def test_metadata_describes_every_column(run_dir, reader):
    schemas = {"lifecycle": LIFECYCLE_SCHEMA, "events": EVENTS_SCHEMA, "profiles": PROFILES_SCHEMA,
               "wheels": WHEELS_SCHEMA}
    for name, schema in schemas.items():
        cols = described(run_dir, name, reader)
        assert list(cols) == schema.names, name
        assert cols == column_descriptions(schema), name
        assert all(isinstance(c["unit"], str) and c["description"] for c in cols.values()), name
    lc = described(run_dir, "lifecycle", reader)
    assert "element i" in lc["order_levels_db"]["description"] and \
        "order i+1 [dB re 1 µm]" in lc["order_levels_db"]["description"]
    assert lc["load_kn"]["unit"] == "kN" and "fleet.load_n" in lc["load_kn"]["description"]
    assert lc["frequency_hz"]["unit"] == "Hz" and "self_excited" in lc["frequency_hz"]["null"]
    assert set(k for k, c in lc.items() if "null" in c) == {"frequency_hz", "dominant_order"}
    dev = described(run_dir, "profiles", reader)["deviation_um"]
    assert dev["unit"] == "µm" and "512 samples of r(θ) − r̄ [µm] at θ_k = 2π (k + ½)/512, k = 0 .. 512 − 1" \
        in dev["description"]
    assert read_metadata(run_dir / "lifecycle.parquet")[COLUMNS_KEY] == json.dumps(lc, ensure_ascii=False)


@pytest.mark.parametrize("how", ["read", "scan"])
def test_polars(run_dir, how):
    def load(name):
        path = run_dir / f"{name}.parquet"
        if how == "read":
            return pl.read_parquet(path)
        return pl.scan_parquet(path, hive_partitioning=True).collect()

    for name in DATASETS:
        df = load(name)
        assert df.schema["shard"] == pl.Int64, name
        assert (df["shard"] == df["wheel_id"].cast(pl.Int64)).all(), name
    lc = load("lifecycle")
    assert lc.height == N_WHEELS * N_STEPS
    assert lc.schema["dominant_order"] == pl.Int16 and lc.schema["frequency_hz"] == pl.Float64
    assert lc["frequency_hz"].is_nan().sum() == 0
    assert np.isfinite(lc["frequency_hz"].max())
    not_se = ~lc["self_excited"]
    assert 0 < not_se.sum() < lc.height
    assert (lc["frequency_hz"].is_null() == not_se).all()
    assert (lc["dominant_order"].is_null() | ~not_se).all()        # null also where the wheel is uniform
    assert lc["dominant_order"].is_not_null().any()
    assert lc.schema["order_levels_db"] == pl.Array(pl.Float32, 40)
    assert load("profiles").schema["deviation_um"] == pl.Array(pl.Float32, 512)
    w = pl.read_parquet(run_dir / "wheels.parquet")
    assert w.height == N_WHEELS and w.schema["load_kn"] == pl.Float64
    for df in (load("events"), load("profiles"), w):
        assert sum(df.null_count().row(0)) == 0


def test_pandas_and_the_summary_get_nan_for_the_nulls(run_dir):
    lc = read_table(run_dir / "lifecycle.parquet").to_pandas()
    assert lc["frequency_hz"].dtype == np.float64 and lc["dominant_order"].dtype == np.float64
    not_se = ~lc["self_excited"].to_numpy(dtype=bool)
    assert np.array_equal(lc["frequency_hz"].isna().to_numpy(), not_se)
    assert np.all(lc["dominant_order"].isna().to_numpy()[not_se])           # and where uniform
    r = fleetwear.load_run(run_dir)
    bands = r.summary["dominant_order_by_diameter_band"]
    orders = [int(k) for band in bands.values() for k in band]        # no "nan" key
    assert orders and all(10 <= o <= 40 for o in orders)
    assert sum(c for band in bands.values() for c in band.values()) == \
        int((lc["dominant_order"].notna() & (lc["status"].astype(str) == "ok")).to_numpy().sum())
    assert np.isfinite(r.summary["median_frequency_hz"])


def test_an_older_run_directory_still_reads(run_dir, tmp_path):
    """Tables of a run from before: zero-padded ``shard=00000`` directories, ``frequency_hz`` NaN
    and ``dominant_order`` an order where not self-excited, both non-nullable. fleetwear reads them
    in shard-number order and resumes them with today's nulls (recorded in a run.json of today's
    format: one without the files' sha256 is refused, tests/test_data_safety.py)."""
    import shutil

    import pyarrow as pa
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    from fleetwear.fleet.run.rundir import RunDir
    from fleetwear.fleet.run.shards import _read_committed
    old = tmp_path / "old"
    shutil.copytree(run_dir, old)
    for name in DATASETS:
        for d in sorted((old / f"{name}.parquet").iterdir()):
            d.rename(d.with_name(f"shard={int(d.name.split('=')[1]):05d}"))
    for p in dataset_files(old / "lifecycle.parquet"):
        t = pq.read_table(p, partitioning=None)
        f = pc.fill_null(t["frequency_hz"], float("nan"))
        n = pc.fill_null(t["dominant_order"], pa.scalar(0, pa.int16()))
        t = t.set_column(t.schema.get_field_index("frequency_hz"), pa.field("frequency_hz", pa.float64(), False), f)
        t = t.set_column(t.schema.get_field_index("dominant_order"), pa.field("dominant_order", pa.int16(), False), n)
        pq.write_table(t, p)
    files = dataset_files(old / "lifecycle.parquet")
    assert [p.parent.name for p in files[::N_STEPS]] == [f"shard={k:05d}" for k in range(N_WHEELS)]
    new, was = read_table(run_dir / "lifecycle.parquet"), read_table(old / "lifecycle.parquet")
    assert was["wheel_id"].equals(new["wheel_id"]) and was["step"].equals(new["step"])
    assert was["frequency_hz"].null_count == 0 and not was.schema.field("dominant_order").nullable
    (old / "summary.json").unlink()                       # recomputed from the old tables
    from fleetwear.io.digest import file_record
    info = json.loads((old / "run.json").read_text())
    info["files"] = {rel: file_record(p) for rel, p in RunDir(old).data_files().items()}
    (old / "run.json").write_text(json.dumps(info))
    r = fleetwear.load_run(old)
    assert r.summary["dominant_order_by_diameter_band"] == fleetwear.load_run(run_dir).summary[
        "dominant_order_by_diameter_band"]
    # a resumed old run: its committed parts come back in today's schema, nulls where not self-excited
    back = _read_committed(RunDir(old), POISONED, SimpleNamespace(next_step=N_STEPS, parts=None))["lifecycle"]
    assert len(back) == N_STEPS and all(t.schema.equals(LIFECYCLE_SCHEMA) for t in back)
    mine = new.filter(pc.equal(new["wheel_id"], POISONED))
    got = pa.concat_tables(back)
    for col in ("frequency_hz", "dominant_order", "self_excited"):
        assert got[col].to_pylist() == mine[col].to_pylist(), col
