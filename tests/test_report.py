"""Run summary (summary.json), the HTML run report and the what-if comparison,
on small synthetic run directories written with the real schemas."""
import json
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest

from fleetwear.fleet import load_config
from fleetwear.fleet.run.summary import (SUMMARY_KEYS, diameter_bands, modal_order, read_summary,
                                     summarise, wheel_lives, write_summary)
from fleetwear.io.field import read_field_cases
from fleetwear.io.parquet import LifecycleWriter
from fleetwear.io.profiles import read_profiles
from fleetwear.io.schema import (EVENTS_SCHEMA, LIFECYCLE_SCHEMA, N_ORDER_LEVELS, PROFILES_SCHEMA,
                                 profiles_schema)
from fleetwear.reporting import build_report, compare_runs, read_run_dir, write_comparison
from fleetwear.reporting.rundir import config_from_metadata

ROOT = Path(__file__).resolve().parents[1]
FIELD = ROOT / "data" / "field" / "dong_cao_2022_table1.csv"
F1_HZ = 578.0
N_WHEELS, N_STEPS, STEP_KM = 30, 10, 10000.0


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "crh3-fleet.toml").with_overrides(
        wheels=N_WHEELS, horizon_km=N_STEPS * STEP_KM)


@pytest.fixture(scope="module")
def field():
    return read_field_cases(FIELD)


def synthetic_tables(order_shift=0, reprofiled=range(10, 16), seed=0):
    """Lifecycle and events columns of 30 wheels x 10 steps of 10,000 km.

    Wheels 0-23 run at 300 km/h (sd 1 km/h), 24-29 at 250 km/h; diameters 831-920 mm,
    0.1 mm loss per step; the wheels in ``reprofiled`` are reprofiled (2 mm) at step 4,
    wheel 0 is replaced at step 3. Self-excited rows have f1 ~ 578 Hz and dominant order
    round(f1 pi D / V) + ``order_shift``.
    """
    rng = np.random.default_rng(seed)
    n = N_WHEELS
    ids = np.arange(n)
    d = 831.0 + 89.0 * ids / (n - 1)
    total = rng.uniform(2e5, 1e6, n)
    dsr = rng.uniform(0, 1.5e5, n)
    growth = rng.uniform(0.1, 0.2, n)           # dB per 1000 km
    main = ids < 24
    lc, ev = [], []
    for s in range(N_STEPS):
        d = d - 0.1
        total = total + STEP_KM
        dsr = dsr + STEP_KM
        event = np.array(["none"] * n, dtype=object)
        before = d.copy()
        if s == 4:
            sel = np.isin(ids, list(reprofiled))
            d = np.where(sel, d - 2.0, d)
            dsr = np.where(sel, 0.0, dsr)
            event[sel] = "reprofile"
            for i in ids[sel]:
                ev.append((i, s, total[i], "reprofile", before[i], d[i], 18.0, "interval"))
        if s == 3:
            ev.append((0, s, total[0], "replace", before[0], 920.0, 3.0, "scrap"))
            d[0], total[0], dsr[0], event[0] = 920.0, 0.0, 0.0, "replace"
        speed = np.where(main, 300.0 + rng.normal(0, 1.0, n), 250.0 + rng.normal(0, 1.5, n))
        se = main | (rng.random(n) < 0.5)
        freq = np.where(se, F1_HZ + rng.normal(0, 2.0, n), np.nan)
        order = np.where(se, np.round(F1_HZ * np.pi * d / 1e3 / (speed / 3.6)) + order_shift,
                         rng.integers(10, 31, n))
        level = -5.0 + growth * dsr / 1e3 + rng.normal(0, 1.0, n)
        levels = np.full((n, N_ORDER_LEVELS), -20.0)
        levels[ids, order.astype(int) - 1] = level
        lc.append({
            "wheel_id": ids, "step": np.full(n, s), "distance_km": total.copy(),
            "distance_since_reprofile_km": dsr.copy(), "diameter_mm": d.copy(),
            "speed_kmh": speed, "load_kn": np.full(n, 80.0), "damping_ratio": np.full(n, 0.0765),
            "self_excited": se, "frequency_hz": freq, "dominant_order": order,
            "polygon_amplitude_um": np.sqrt(2.0) * 10 ** (level / 20.0), "polygon_level_db": level,
            "mean_wear_mm": np.full(n, 0.05), "event": event.astype(str), "order_levels_db": levels,
        })
    cols = ("wheel_id", "step", "distance_km", "event", "diameter_before_mm", "diameter_after_mm",
            "polygon_level_db", "reason")
    events = {c: np.array([e[j] for e in ev]) for j, c in enumerate(cols)}
    return lc, events


def synthetic_profiles(lc, wheels=(2, 5, 8, 11, 14), k=512, seed=1):
    """Profiles of a few wheels: a residual plus the dominant-order sine of the lifecycle level."""
    rng = np.random.default_rng(seed)
    th = 2 * np.pi * np.arange(k) / k
    rows = {"wheel_id": [], "step": [], "distance_km": [], "diameter_mm": [], "deviation_um": []}
    for cols in lc:
        for w in wheels:
            amp = np.sqrt(2.0) * 10 ** (cols["polygon_level_db"][w] / 20.0)
            n = int(cols["dominant_order"][w])
            dev = amp * np.cos(n * th + 0.3) + 0.3 * np.cos(rng.integers(1, 9) * th + rng.random())
            rows["wheel_id"].append(w)
            rows["step"].append(int(cols["step"][w]))
            rows["distance_km"].append(cols["distance_km"][w])
            rows["diameter_mm"].append(cols["diameter_mm"][w])
            rows["deviation_um"].append(dev - dev.mean())
    return {c: np.asarray(v) for c, v in rows.items()}


def write_run(run_dir, cfg, field_cases=None, with_summary=True, **kw):
    """A synthetic run directory like ``fleetwear run`` writes."""
    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    lc, events = synthetic_tables(**kw)
    with LifecycleWriter(run_dir / "lifecycle.parquet", LIFECYCLE_SCHEMA, config=cfg) as w:
        for cols in lc:
            w.write(cols)
    with LifecycleWriter(run_dir / "events.parquet", EVENTS_SCHEMA, config=cfg) as w:
        w.write(events)
    with LifecycleWriter(run_dir / "profiles.parquet", PROFILES_SCHEMA, config=cfg) as w:
        w.write(synthetic_profiles(lc))
    if with_summary:
        lc_df = pd.read_parquet(run_dir / "lifecycle.parquet")
        ev_df = pd.read_parquet(run_dir / "events.parquet")
        write_summary(summarise(lc_df, ev_df, cfg, field_cases, wall_time_s=1.5),
                      run_dir / "summary.json")
    return record_run(run_dir, cfg)


def record_run(run_dir, cfg):
    """Record the files of the synthetic run directory ``run_dir`` in its run.json as a complete
    run's (as ``fleetwear run`` does at its end: size and sha256 of each); again after a file is added."""
    from fleetwear.fleet.run import checkpoint
    from fleetwear.fleet.run.rundir import RunDir
    d = RunDir(run_dir)
    info = d.info() or {"format": checkpoint.RUN_FORMAT, "complete": False, "config_name": cfg.name,
                        "config_fingerprint": checkpoint.config_fingerprint(cfg), "wheels": cfg.fleet.wheels,
                        "steps": cfg.run.n_steps, "shard_wheels": cfg.fleet.wheels, "line_method": "refined",
                        "overrides": dict(cfg.overrides), "replaces": None}
    d.write_info(info)
    d.mark_complete(info)
    return Path(run_dir)


def frames(lc, events):
    lc_df = pd.concat([pd.DataFrame({k: v for k, v in c.items() if k != "order_levels_db"})
                       for c in lc], ignore_index=True)
    return lc_df, pd.DataFrame(events)


# -- summary ----------------------------------------------------------------------------

def test_rates_and_keys(cfg, field):
    lc_df, ev_df = frames(*synthetic_tables())
    s = summarise(lc_df, ev_df, cfg, field, wall_time_s=2.0)
    assert all(k in s for k in SUMMARY_KEYS)
    assert s["wheels"] == 30 and s["horizon_km"] == 100000.0
    # 6 reprofilings and 1 replacement over 30 wheels x 0.1 million km
    assert s["reprofilings_per_wheel_per_million_km"] == pytest.approx(2.0)
    assert s["replacements_per_wheel_per_million_km"] == pytest.approx(1 / 3)
    assert s["share_self_excited"] == pytest.approx(lc_df["self_excited"].mean())
    lv = lc_df["polygon_level_db"]
    assert s["polygon_level_db"]["mean"] == pytest.approx(lv.mean())
    assert s["polygon_level_db"]["p95"] == pytest.approx(np.percentile(lv, 95))
    assert s["median_frequency_hz"] == pytest.approx(F1_HZ, abs=1.0)
    assert s["wall_time_s"] == 2.0
    bands = s["dominant_order_by_diameter_band"]
    assert list(bands) == ["830-850", "850-870", "870-890", "890-910", "910-920"]
    assert sum(sum(b.values()) for b in bands.values()) == int(lc_df["self_excited"].sum())
    json.dumps(s, allow_nan=False)  # strict JSON


def test_field_check_right_and_wrong_orders(cfg, field):
    ok = summarise(*frames(*synthetic_tables()), cfg, field)["field_check"]
    assert ok["all_ok"] is True
    assert [c["modal_order"] for c in ok["cases"]] == [20, 19, 18]
    assert [c["expected_order"] for c in ok["cases"]] == [20, 19, 18]
    assert all(c["rows"] > 0 for c in ok["cases"])
    bad = summarise(*frames(*synthetic_tables(order_shift=3)), cfg, field)["field_check"]
    assert bad["all_ok"] is False
    assert [c["modal_order"] for c in bad["cases"]] == [23, 22, 21]
    assert not any(c["ok"] for c in bad["cases"])
    none = summarise(*frames(*synthetic_tables()), cfg, None)["field_check"]
    assert none == {"cases": [], "all_ok": False, "tolerance": none["tolerance"]}


def test_field_check_windows(cfg):
    """Rows outside ±5 km/h or ±10 mm do not count; no matching row fails the case."""
    lc = pd.DataFrame({"self_excited": [True, True, True, False, True],
                       "speed_kmh": [300.0, 305.0, 306.0, 300.0, 300.0],
                       "diameter_mm": [915.0, 925.0, 915.0, 915.0, 926.0],
                       "dominant_order": [20, 20, 7, 7, 7]})
    cases = pd.DataFrame({"case": ["a", "b"], "speed_kmh": [300.0, 200.0], "diameter_mm": [915.0, 915.0],
                          "order_low": [19, 10], "order_high": [21, 30]})
    from fleetwear.fleet.run.summary import field_check
    fc = field_check(lc, cases)
    assert [c["rows"] for c in fc["cases"]] == [2, 0]
    assert [c["modal_order"] for c in fc["cases"]] == [20, None]
    assert [c["expected_order"] for c in fc["cases"]] == [[19, 21], [10, 30]]
    assert fc["all_ok"] is False
    assert modal_order([3, 5, 5, 3]) == 3  # ties go to the lowest order


def test_wheel_life_hand_made(cfg):
    """0.9 mm per 10,000 km and 90 mm usable: every wheel lives 10^6 km, observed or not."""
    rows = []
    d = {"A": 900.0, "B": 834.5, "C": 831.8}  # B, C reach 830 mm when replaced
    for s in range(10):
        for w, key in enumerate("ABC"):
            ev = "none"
            if s > 0:
                d[key] -= 0.9
            if (key == "B" and s == 5) or (key == "C" and s in (2, 8)):
                d[key], ev = 920.0, "replace"
            rows.append({"wheel_id": w, "step": s, "diameter_mm": d[key], "event": ev})
    lc = pd.DataFrame(rows)
    lives, basis = wheel_lives(lc, None, cfg, daily_km=2000.0)
    by = {(r.wheel_id, r.segment): r for r in lives.itertuples()}
    for key in [(0, 0), (1, 0), (1, 1), (2, 0), (2, 2)]:
        assert by[key].life_km == pytest.approx(1e6, rel=1e-9), key
    assert by[(2, 1)].life_km == pytest.approx(60000.0)   # installed at step 2, replaced at step 8
    assert by[(2, 1)].observed_install and by[(2, 1)].observed_replacement
    assert basis["fully_observed"] == 1 and basis["wheels"] == 6
    assert by[(0, 0)].life_years == pytest.approx(1e6 / (365 * 2000.0))
    assert basis["fleet_rate_mm_per_100000_km"] == pytest.approx(9.0)


def test_daily_km_from_the_sampled_fleet(cfg):
    """Years use the daily km a run passes (its sampled fleet, FleetResult.fleet); nothing
    re-draws the fleet: without it the expectation of operation.daily_km is used."""
    from fleetwear.fleet import sample_fleet
    lc_df, ev_df = frames(*synthetic_tables())
    daily = sample_fleet(cfg).daily_km
    lives, basis = wheel_lives(lc_df, ev_df, cfg, daily_km=daily)
    np.testing.assert_allclose(lives["daily_km"], daily[lives["wheel_id"]])
    assert basis["daily_km_source"] == "argument daily_km"
    s = summarise(lc_df, ev_df, cfg, daily_km=daily)
    assert s["mean_wheel_life_km"] == pytest.approx(lives["life_km"].mean())
    assert s["mean_wheel_life_years"] == pytest.approx(lives["life_years"].mean())
    plain, basis = wheel_lives(lc_df, ev_df, cfg)
    assert basis["daily_km_source"] == "E[operation.daily_km]"
    np.testing.assert_allclose(plain["daily_km"], cfg.operation.daily_km.expected_value())


def test_diameter_bands():
    edges, labels = diameter_bands(830.0, 920.0)
    assert labels == ["830-850", "850-870", "870-890", "890-910", "910-920"]
    assert diameter_bands(830.0, 910.0)[1][-1] == "890-910"


# -- profiles file ----------------------------------------------------------------------

def test_profiles_round_trip(tmp_path, cfg):
    assert PROFILES_SCHEMA.field("deviation_um").type.list_size == 512
    assert profiles_schema(64).field("deviation_um").type.list_size == 64
    lc, _ = synthetic_tables()
    cols = synthetic_profiles(lc[:2])
    with LifecycleWriter(tmp_path / "p.parquet", PROFILES_SCHEMA, config=cfg) as w:
        w.write(cols)
    assert pq.read_schema(tmp_path / "p.parquet").remove_metadata().equals(PROFILES_SCHEMA)
    df, dev = read_profiles(tmp_path / "p.parquet")
    assert dev.shape == (10, 512) and dev.dtype == np.float32
    np.testing.assert_allclose(dev, cols["deviation_um"], atol=1e-4)
    assert list(df["wheel_id"]) == list(cols["wheel_id"])
    df2, dev2 = read_profiles(tmp_path / "p.parquet", wheel_ids=[5])
    assert set(df2["wheel_id"]) == {5} and dev2.shape == (2, 512)


# -- report and comparison --------------------------------------------------------------

def test_build_report_self_contained(tmp_path, cfg, field):
    run = write_run(tmp_path / "run", cfg, field)
    out = build_report(run)
    assert out == run / "report.html"
    text = out.read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?\s*(https?:)?//""", text, re.I)
    assert "http://" not in text and "https://" not in text
    assert "<script" not in text.lower() and "<link" not in text.lower()
    assert len(re.findall(r'<img [^>]*src="data:image/png;base64,', text)) >= 5
    import html
    assert html.escape(cfg.toml_text, quote=True) in text     # the config, escaped
    assert 'name = &quot;crh3-fleet&quot;' in text
    assert f"seed</td><td>{cfg.run.seed}</td>" in text
    assert "crh3-915" in text and "FAIL" not in text.split("Field check")[1].split("<h2>")[0]


def test_load_run_config_and_recomputed_summary(tmp_path, cfg, field):
    run = write_run(tmp_path / "run", cfg, with_summary=False)
    data = read_run_dir(run, field_file=FIELD)
    assert data.config.fleet.wheels == 30 and data.config.run.horizon_km == 1e5
    assert config_from_metadata(data.metadata).run.seed == cfg.run.seed
    assert data.summary["reprofilings_per_wheel_per_million_km"] == pytest.approx(2.0)
    assert data.summary["field_check"]["all_ok"] is True
    assert any("recomputed" in n for n in data.notes)


def test_compare_runs(tmp_path, cfg, field):
    a = write_run(tmp_path / "baseline", cfg, field)
    b = write_run(tmp_path / "what-if", cfg, field, order_shift=3, reprofiled=range(0, 12))
    table, text = compare_runs([a, b])
    assert list(table["run"]) == ["baseline", "what-if"]
    assert table["reprofilings_per_million_km"].tolist() == pytest.approx([2.0, 4.0])
    assert table["replacements_per_million_km"].tolist() == pytest.approx([1 / 3, 1 / 3])
    assert table["field_check_ok"].tolist() == [True, False]
    sa = read_summary(a / "summary.json")
    assert table.loc[0, "mean_life_km"] == pytest.approx(sa["mean_wheel_life_km"])
    assert table.loc[0, "polygon_level_p95_db"] == pytest.approx(sa["polygon_level_db"]["p95"])
    assert table.loc[1, "share_self_excited"] == pytest.approx(
        read_summary(b / "summary.json")["share_self_excited"])
    assert "https://" not in text and "http://" not in text
    ex = read_summary(b / "summary.json")["polygon_exposure"]
    assert table.loc[1, "share_km_above_watch"] == pytest.approx(ex["share_km_above_watch"])
    assert table.loc[1, "level_at_distance_db"] == pytest.approx(ex["level_at_distance_db"])
    assert len(re.findall(r'src="data:image/png;base64,', text)) == 9  # one bar chart per metric
    out = write_comparison([a, b], tmp_path / "cmp.html")
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
