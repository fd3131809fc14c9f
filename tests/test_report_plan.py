"""The report's planning screen (issue 22 item 6): calendar dates from ``run.start_date``, the
watch list under any policy and the verdict on the policy, each checked by hand."""
import dataclasses
import datetime

import numpy as np
import pandas as pd
import pytest

from fleetwear.fleet import load_config, parse_config
from fleetwear.fleet.run.exposure import at_distance, km_above, row_km_above, step_levels
from fleetwear.reporting import read_run_dir
from fleetwear.reporting.planning import (WATCH_COLUMNS, end_dates, plan_section, policy_verdict,
                                          watch_list)
from fleetwear.reporting.rundir import RunData, report_view
from fleetwear.reporting.workshop import monthly_load, on_day
from fleetwear.reporting.worklist import worklist
from test_report import N_STEPS, N_WHEELS, ROOT, STEP_KM, write_run
from test_report_actions import with_fleet

START = datetime.date(2027, 1, 15)


def dated(cfg, **maintenance):
    """``cfg`` starting on :data:`START`, with ``maintenance`` fields replaced."""
    return dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, start_date=START),
                               maintenance=dataclasses.replace(cfg.maintenance, **maintenance))


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "crh3-fleet.toml").with_overrides(
        wheels=N_WHEELS, horizon_km=N_STEPS * STEP_KM)


@pytest.fixture(scope="module")
def run(tmp_path_factory, cfg):
    """A synthetic interval-policy run that starts on START; watch level 13 dB."""
    c = dated(cfg, watch_level_db=13.0)
    d = with_fleet(write_run(tmp_path_factory.mktemp("plan") / "run", c), c)
    return report_view(read_run_dir(d))


# -- the config keys ---------------------------------------------------------------------

def test_start_date_and_watch_keys_are_read_and_defaulted(cfg):
    assert cfg.run.start_date is None                                   # default: the run's day
    assert cfg.maintenance.watch_level_db == 12.0 and cfg.maintenance.watch_share == 0.05
    text = (ROOT / "configs" / "crh3-fleet.toml").read_text()
    assert "maintenance.watch_level_db" in parse_config(text).assumed_defaults_used
    c = parse_config(text.replace("seed = 1", 'seed = 1\nstart_date = "2027-01-15"'))
    assert c.run.start_date == START
    c = parse_config(text.replace("seed = 1", "seed = 1\nstart_date = 2027-01-15")
                     .replace("interval_km = 250000.0", "threshold_db = 14.5\nwatch_share = 0.2"))
    assert c.run.start_date == START
    # a threshold policy watches at its own level unless told otherwise
    assert c.maintenance.watch_level_db == 14.5 and c.maintenance.watch_share == 0.2


def test_a_run_records_its_start_date(tmp_path):
    from fleet_cases import SHARD_TOML
    import fleetwear
    cfg = fleetwear.load_config(parse_config(SHARD_TOML, name="shards"), horizon_km=10000)
    res = fleetwear.run(cfg, tmp_path / "undated", progress=False)
    today = datetime.datetime.now(datetime.timezone.utc).date()
    assert res.summary["start_date"] in {today.isoformat(), (today - datetime.timedelta(days=1)).isoformat()}
    cfg2 = dataclasses.replace(cfg, run=dataclasses.replace(cfg.run, start_date=START))
    res2 = fleetwear.run(cfg2, tmp_path / "dated", progress=False)
    assert res2.summary["start_date"] == "2027-01-15"
    assert report_view(read_run_dir(tmp_path / "dated")).start_date == START


# -- exposure: km above a level ------------------------------------------------------------

def test_km_above_a_level_linear_in_db():
    start = [10.0, 14.0, 13.0, 8.0, np.nan, 12.0]
    end = [14.0, 10.0, 15.0, 9.0, 13.0, 12.0]
    assert list(km_above(start, end, 12.0, 1000.0)) == [500.0, 500.0, 1000.0, 0.0, 0.0, 1000.0]


def test_a_step_ends_at_the_level_before_its_cut():
    lc = pd.DataFrame({"wheel_id": [0, 0, 0, 1, 1, 1], "step": [0, 1, 2, 0, 1, 2],
                       "polygon_level_db": [5.0, 2.0, 7.0, 1.0, 2.0, 3.0],
                       "distance_since_reprofile_km": [10.0, 0.0, 10.0, 5.0, 15.0, 25.0]})
    ev = pd.DataFrame({"wheel_id": [0], "step": [1], "polygon_level_db": [13.0]})
    shuffled = lc.iloc[[4, 0, 5, 2, 1, 3]]
    start, end = step_levels(shuffled, ev)
    assert list(start) == [1.0, 5.0, 2.0, 2.0, 5.0, 1.0]
    assert list(end) == [2.0, 5.0, 3.0, 7.0, 13.0, 1.0]
    # wheel 0 over step 1: 5 -> 13 dB, above 12 dB for the last 1/8 of 1000 km
    assert list(row_km_above(lc, ev, 12.0, 1000.0)) == [0.0, 125.0, 0.0, 0.0, 0.0, 0.0]
    assert list(at_distance(lc, 10.0, 10.0)) == [True, False, True, True, False, False]   # [5, 15) km


# -- dates -------------------------------------------------------------------------------

def test_worklist_due_dates_by_hand(run):
    fin, cfg = run.final_state, run.config
    wl = worklist(fin, cfg, fleet=run.fleet, events=run.events, due_within_km=np.inf,
                  start_date=START, horizon_km=N_STEPS * STEP_KM)
    daily = run.fleet.set_index("wheel_id")["daily_km"]
    assert len(wl)
    for r in wl.itertuples():
        days = (N_STEPS * STEP_KM + r.due_in_km) / daily[r.wheel_id]
        assert r.due_date == (START + datetime.timedelta(days=int(days))).isoformat()
    assert (worklist(fin, cfg, fleet=run.fleet)["due_date"] == "").all()    # no start: no dates


def test_end_dates_are_the_horizon_at_each_trainsets_daily_km(run):
    daily = run.fleet["daily_km"]
    days = N_STEPS * STEP_KM / daily
    assert end_dates(run) == (on_day(START, days.min()).isoformat(), on_day(START, days.max()).isoformat())


def test_monthly_load_in_calendar_months():
    ev = pd.DataFrame({"wheel_id": [0, 1, 1, 0], "step": [0, 0, 3, 9],
                       "event": ["reprofile", "reprofile", "replace", "reprofile"]})
    per = pd.Series([1000.0, 2000.0], index=[0, 1])
    # days 10, 5, 20, 100 after 2027-01-25: Feb 4, Jan 30, Feb 14, May 5
    load = monthly_load(ev, 10000.0, per, None, last_day=100.0, start_date=datetime.date(2027, 1, 25))
    assert list(load["calendar_month"]) == ["2027-01", "2027-02", "2027-03", "2027-04", "2027-05"]
    assert list(load["reprofilings"]) == [1, 1, 0, 0, 1] and list(load["replacements"]) == [0, 1, 0, 0, 0]
    assert list(load["first_day"]) == [0.0, 7.0, 35.0, 66.0, 96.0]
    assert list(load["last_day"][:-1]) == [7.0, 35.0, 66.0, 96.0] and load["last_day"].iloc[-1] == 100.0
    # across a year's end
    dec = monthly_load(ev, 10000.0, per, None, start_date=datetime.date(2027, 12, 28))
    assert list(dec["calendar_month"])[:2] == ["2027-12", "2028-01"]


# -- watch list and verdict --------------------------------------------------------------

def test_watch_list_holds_every_wheel_above_the_watch_level(run):
    fin = run.final_state
    rows = watch_list(run)
    assert tuple(rows.columns) == WATCH_COLUMNS
    above = set(fin.loc[fin["polygon_level_db"] > 13.0, "wheel_id"])
    assert 0 < len(above) < len(fin)                    # the fixture crosses the level
    assert set(rows["wheel_id"]) == above
    assert rows["polygon_level_db"].is_monotonic_decreasing
    # the interval policy reprofiles each of them when its interval runs out
    interval = run.config.maintenance.interval_km
    by_id = fin.set_index("wheel_id")
    for r in rows.itertuples():
        assert r.due_in_km == pytest.approx(max(interval - by_id.loc[r.wheel_id, "distance_since_reprofile_km"], 0.0))
        assert r.due_date >= end_dates(run)[0] and r.reason == "interval due"
    lower = dataclasses.replace(run, config=dated(run.config, watch_level_db=-100.0))
    assert len(watch_list(lower)) == len(fin)


def test_verdict_share_by_hand(cfg):
    lc = pd.DataFrame({"wheel_id": [0, 0, 1, 1], "step": [0, 1, 0, 1],
                       "polygon_level_db": [10.0, 14.0, 13.0, 13.0],
                       "distance_since_reprofile_km": [1e4, 2e4, 1e4, 2e4], "status": ["ok"] * 4})
    ev = pd.DataFrame({"wheel_id": [], "step": [], "polygon_level_db": [], "event": []})
    run = RunData(path=ROOT, metadata={}, config=dated(cfg, watch_level_db=12.0, watch_share=0.5),
                  config_error=None, lifecycle=lc, events=ev, profiles=None, deviation_um=None,
                  summary={}, field_cases=None)
    v = policy_verdict(run)
    # wheel 0: step 0 at 10 dB (0 km), step 1 10 -> 14 dB (half); wheel 1 above throughout
    step = cfg.run.step_km
    assert v["km_above"] == pytest.approx(0.5 * step + 2 * step)
    assert v["wheel_km"] == 4 * step and v["share_above"] == pytest.approx(2.5 / 4)
    assert v["holds"] is False
    held = policy_verdict(dataclasses.replace(run, config=dated(cfg, watch_level_db=12.0, watch_share=0.7)))
    assert held["holds"] is True
    lc.loc[3, "status"] = "nonfinite"                   # as in the summary: such wheels left out
    assert policy_verdict(run)["share_above"] == pytest.approx(0.5 / 2)


def test_plan_section_says_dates_verdict_and_watch_list(run):
    html = plan_section(run, None, "reprofile every 250,000 km")
    assert 'id="dates"' in html and "The run starts on 2027-01-15" in html
    assert 'id="verdict"' in html and "Verdict:" in html
    n = len(watch_list(run))
    assert f"Watch list: {n:,} wheels above 13 dB" in html
    if n > 10:
        assert 'download="watch-list.csv"' in html


def test_extrapolated_lives_are_marked_in_the_summary_table(run):
    from fleetwear.reporting.html import render_report
    life = run.summary["life_estimate"]
    assert life["fully_observed"] < life["wheels"]
    html = render_report(run)
    mark = f"mean wheel life (extrapolated: {life['fully_observed']:,} of {life['wheels']:,} lives observed)"
    assert html.count(mark) == 2                                         # in km and in years


@pytest.mark.parametrize("step_km", [1000.0, 2000.0, 5000.0, 10000.0])
def test_exposure_does_not_depend_on_the_step(step_km):
    """A polygon growing exponentially (linear in dB, -20 dB + 0.6 dB per 1,000 km over
    60,000 km) is above 12 dB for the last 6,667 km and at -14 dB 10,000 km after its
    reprofiling, whatever the mileage step the run took."""
    d = np.arange(step_km, 60000.0 + 1.0, step_km)
    lc = pd.DataFrame({"wheel_id": 0, "step": np.arange(d.size), "polygon_level_db": -20.0 + 0.6e-3 * d,
                       "distance_since_reprofile_km": d})
    assert row_km_above(lc, None, 12.0, step_km).sum() == pytest.approx(60000.0 - 32.0 / 0.6e-3)
    lv = lc["polygon_level_db"].to_numpy()[at_distance(lc, step_km)]
    assert lv.tolist() == pytest.approx([-14.0])
