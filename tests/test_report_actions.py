"""What the run report gives a maintenance engineer to act on: the observed/extrapolated life
sentence, the worklist (page and worklist.csv), the workshop load per month and the cut per
reprofiling; and the comparison's differences with bootstrap confidence intervals. On the
small synthetic run directories of test_report (30 wheels x 10 steps), with a sampled fleet."""
import dataclasses
import re

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from fleetwear.fleet import load_config, sample_fleet
from fleetwear.fleet.run.result import fleet_table
from fleetwear.reporting import compare_runs, read_run_dir, write_report
from fleetwear.reporting.compare import METRICS, reading
from fleetwear.fleet.run.metrics import metric_values, result_stats
from fleetwear.reporting.sections import life_sentence
from fleetwear.reporting.workshop import MONTH_DAYS, cut_stats, monthly_load
from fleetwear.reporting.worklist import WORKLIST_COLUMNS, final_state, worklist
from test_report import FIELD, N_STEPS, N_WHEELS, ROOT, STEP_KM, record_run, write_run

DUE_KM = 20000.0


@pytest.fixture(scope="module")
def cfg():
    return load_config(ROOT / "configs" / "crh3-fleet.toml").with_overrides(
        wheels=N_WHEELS, horizon_km=N_STEPS * STEP_KM)


def with_fleet(run_dir, cfg):
    """A synthetic run directory with the sampled fleet (wheels.parquet) of ``cfg``."""
    pq.write_table(fleet_table(cfg, sample_fleet(cfg)), run_dir / "wheels.parquet")
    return record_run(run_dir, cfg)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory, cfg):
    from fleetwear.io.field import read_field_cases
    return with_fleet(write_run(tmp_path_factory.mktemp("act") / "base", cfg, read_field_cases(FIELD)), cfg)


@pytest.fixture(scope="module")
def result(run_dir):
    return read_run_dir(run_dir)


# -- the sentence at the top -------------------------------------------------------------

def test_life_sentence_says_what_is_observed():
    s = {"life_estimate": {"wheels": 1126, "fully_observed": 0}, "mean_wheel_life_years": 8.46}
    assert life_sentence(s, (330.2, 300.0, 360.0)) == \
        "0 of 1,126 wheel lives observed; the 8.5-year mean life is extrapolated from 330 simulated days."
    s["life_estimate"]["fully_observed"] = 26
    assert life_sentence(s, (330.0, 330.0, 330.0)).startswith(
        "26 of 1,126 wheel lives observed; the other 1,100 are extrapolated")
    s["life_estimate"]["fully_observed"] = 1126
    assert life_sentence(s, (330.0, 330.0, 330.0)) == \
        "All 1,126 wheel lives observed over 330 simulated days; the mean life is 8.5 years."
    # more lives than positions: the wheels fitted at replacements are named
    s["life_estimate"].update(fully_observed=0, positions=1024, fitted_in_run=102)
    assert life_sentence(s, (330.0, 330.0, 330.0)).startswith(
        "0 of 1,126 wheel lives (1,024 positions and 102 wheels fitted at replacements) observed")


def test_report_opens_with_the_life_sentence(result, run_dir, tmp_path):
    page = write_report(result, tmp_path / "report.html").read_text(encoding="utf-8")
    life = result.summary["life_estimate"]
    days = N_STEPS * STEP_KM / result.fleet["daily_km"].to_numpy()
    assert (life["fully_observed"], life["wheels"]) == (0, N_WHEELS + 1)     # wheel 0 replaced once
    assert (life["positions"], life["fitted_in_run"]) == (N_WHEELS, 1)
    want = (f"0 of {N_WHEELS + 1} wheel lives ({N_WHEELS} positions and 1 wheel fitted at a replacement) observed; the "
            f"{result.summary['mean_wheel_life_years']:.1f}-year mean life is extrapolated from "
            f"{days.mean():,.0f} simulated days.")
    assert want in page
    first_h2 = page.index("<h2>")
    assert page.index('<div class="headline">') < first_h2 and page.index(want) < first_h2
    # the order of the sections
    heads = re.findall(r"<h2>(.*?)</h2>", page)
    assert heads[:3] == [f"Worklist: wheels to reprofile within {DUE_KM:,.0f} km",
                         "Workshop load per month", "Summary"]
    # no Python repr or call anywhere outside the collapsed raw blocks
    shown = re.sub(r"<details>.*?</details>", "", page, flags=re.S)
    shown = re.sub(r"data:[^\"]+", "", shown)
    assert "sample_fleet" not in shown and "argument daily_km" not in shown
    assert not re.search(r"\b\w+\([\w.=, ]*\)", re.sub(r"<[^>]+>", " ", shown).replace("f₁πD/V", "")), \
        re.search(r"\b\w+\([\w.=, ]*\)", re.sub(r"<[^>]+>", " ", shown))
    assert "<details><summary>Summary (raw JSON" in page


# -- worklist ----------------------------------------------------------------------------

def test_worklist_rows_and_csv(result, tmp_path):
    out = write_report(result, tmp_path / "report.html")
    page = out.read_text(encoding="utf-8")
    csv = pd.read_csv(tmp_path / "worklist.csv")
    assert list(csv.columns) == list(WORKLIST_COLUMNS)
    lc = result.lifecycle
    last = lc[lc["step"] == lc["step"].max()].set_index("wheel_id")
    left = 250000.0 - last["distance_since_reprofile_km"]                 # interval_km of the config
    due = left[left <= DUE_KM].clip(lower=0).sort_values(kind="stable")
    assert 0 < len(csv) == len(due) < N_WHEELS
    assert sorted(csv["wheel_id"]) == sorted(due.index)
    assert csv["due_in_km"].is_monotonic_increasing
    np.testing.assert_allclose(csv.set_index("wheel_id").loc[due.index, "due_in_km"], due, atol=0.05)
    assert list(csv["rank"]) == list(range(1, len(csv) + 1))
    assert (csv["reason"] == "interval due").all()
    fleet = result.fleet.set_index("wheel_id")
    for r in csv.itertuples():
        assert (r.trainset, r.car, r.position) == tuple(fleet.loc[r.wheel_id, ["trainset", "car", "position"]])
        assert r.due_in_days == pytest.approx(r.due_in_km / fleet.loc[r.wheel_id, "daily_km"], abs=0.01)
    assert '<a href="worklist.csv">worklist.csv</a>' in page
    assert 'download="worklist.csv" href="data:text/csv;base64,' in page
    table = page.split("<h2>Worklist")[1].split("<h2>")[0]
    assert table.count("<tr>") == min(len(csv), 30) + 1                    # header and rows


def test_a_run_directory_gets_its_worklist_csv_and_only_that(tmp_path, cfg):
    """worklist.csv is one of a run directory's own files (fleet.run.rundir.RUN_FILES): its
    report.html writes it; another page there keeps the CSV inside itself."""
    from fleetwear.fleet.run.rundir import RUN_FILES
    assert "worklist.csv" in RUN_FILES
    run = with_fleet(write_run(tmp_path / "run", cfg), cfg)
    page = write_report(read_run_dir(run), run / "report.html").read_text(encoding="utf-8")
    assert (run / "worklist.csv").is_file() and 'href="worklist.csv"' in page
    other = write_report(read_run_dir(run), run / "other.html").read_text(encoding="utf-8")
    assert not (run / "other.worklist.csv").exists() and 'download="worklist.csv"' in other


def test_worklist_threshold_policy(result, cfg):
    """Above the threshold: due now; below, growing: projected from its last step; the rest
    and the wheels too far off are not listed."""
    fin = final_state(result, (10, 30))
    assert len(fin) == N_WHEELS and fin["step"].eq(N_STEPS - 1).all()
    pol = dataclasses.replace(cfg, maintenance=dataclasses.replace(cfg.maintenance, interval_km=None,
                                                                   threshold_db=10.0))
    fin = fin.assign(threshold_level_db=np.linspace(0.0, 14.5, N_WHEELS),
                     threshold_growth_db_per_km=np.r_[np.full(N_WHEELS - 5, 5e-4), np.full(5, -1.0)])
    rows = worklist(fin, pol, fleet=result.fleet, events=result.events, due_within_km=DUE_KM)
    level = fin.set_index("wheel_id")["threshold_level_db"]
    above = set(level.index[level > 10.0])
    projected = set(level.index[(level <= 10.0) & ((10.0 - level) / 5e-4 <= DUE_KM)])
    assert set(rows["wheel_id"]) == above | projected
    n = len(above)
    assert (rows["due_in_km"].iloc[:n] == 0).all() and (rows["reason"].iloc[:n] == "above 10 dB").all()
    assert rows["threshold_level_db"].iloc[:n].is_monotonic_decreasing    # the worst first
    assert (rows["reason"].iloc[n:] == "projected to reach 10 dB").all()
    assert rows["due_in_km"].iloc[n:].is_monotonic_increasing
    # an interval-policy fleet checked against a level given by hand
    both = worklist(fin, cfg, fleet=result.fleet, due_within_km=DUE_KM, threshold_db=10.0)
    assert above <= set(both["wheel_id"])


def test_a_due_date_past_the_calendar_is_said_not_raised(result, cfg):
    """The watch list projects without a distance limit: a level creeping up at 1e-12 dB/km is
    due in 1e13 km, past 9999-12-31, which reads as such instead of overflowing the date."""
    import datetime
    from fleetwear.reporting.workshop import CALENDAR_END
    fin = final_state(result, (10, 30)).assign(threshold_level_db=5.0, threshold_growth_db_per_km=1e-12)
    pol = dataclasses.replace(cfg, maintenance=dataclasses.replace(cfg.maintenance, interval_km=None,
                                                                   threshold_db=10.0))
    rows = worklist(fin, pol, fleet=result.fleet, due_within_km=np.inf, start_date=datetime.date(2026, 1, 1),
                    horizon_km=1e5)
    assert len(rows) == N_WHEELS and (rows["due_date"] == CALENDAR_END).all()


# -- workshop load -----------------------------------------------------------------------

def test_monthly_load_sums_equal_the_event_counts(result):
    ev = result.events
    per = result.daily_km()
    load = monthly_load(ev, STEP_KM, per, None, fleet=result.fleet)
    kinds = ev["event"].astype(str)
    assert load["reprofilings"].sum() == (kinds == "reprofile").sum() == 6
    assert load["replacements"].sum() == (kinds == "replace").sum() == 1
    assert (load["total"] == load["reprofilings"] + load["replacements"]).all()
    assert list(load["month"]) == list(range(1, len(load) + 1))
    for e in ev.itertuples():                                   # each event in its month
        day = (e.step + 1) * STEP_KM / per[e.wheel_id]
        row = load.iloc[int(np.ceil(day / MONTH_DAYS)) - 1]
        assert row["first_day"] < day <= row["last_day"] + 1e-9
    assert load["trainsets"].max() >= 1
    s = result.summary["events"]
    assert (load["reprofilings"].sum(), load["replacements"].sum()) == (s["reprofile"], s["replace"])


def test_monthly_load_hand_made():
    ev = pd.DataFrame({"wheel_id": [0, 1, 1, 0], "step": [0, 0, 3, 9],
                       "event": ["reprofile", "reprofile", "replace", "reprofile"]})
    per = pd.Series([1000.0, 2000.0], index=[0, 1])
    load = monthly_load(ev, 10000.0, per, None, last_day=100.0)
    # days: 10, 5, 20, 100 -> months 1, 1, 1, 4
    assert list(load["reprofilings"]) == [2, 0, 0, 1] and list(load["replacements"]) == [1, 0, 0, 0]
    assert load["last_day"].iloc[-1] == pytest.approx(100.0)


def test_cut_stats(result):
    c = cut_stats(result.events)
    rep = result.events[result.events["event"].astype(str) == "reprofile"]
    cut = rep["diameter_before_mm"] - rep["diameter_after_mm"]
    assert c["cuts"] == 6 and c["mean_mm"] == pytest.approx(cut.mean())
    assert c["p95_mm"] == pytest.approx(np.percentile(cut, 95))
    assert cut_stats(None) == {"cuts": 0, "mean_mm": None, "p95_mm": None, "max_mm": None, "total_mm": None}


def test_workshop_section_on_the_page(result, tmp_path):
    page = write_report(result, tmp_path / "report.html").read_text(encoding="utf-8")
    sec = page.split("<h2>Workshop load per month</h2>")[1].split("<h2>")[0]
    assert "6 reprofilings and 1 replacements" in sec
    assert 'alt="workshop_load"' in sec and "95th percentile [mm]" in sec


# -- comparison --------------------------------------------------------------------------

def test_metrics_with_unit_weights_are_the_summary(result):
    s = result.summary
    v = metric_values(result_stats(result))
    assert v["reprofilings_per_million_km"] == pytest.approx(s["reprofilings_per_wheel_per_million_km"])
    assert v["replacements_per_million_km"] == pytest.approx(s["replacements_per_wheel_per_million_km"])
    assert v["mean_life_km"] == pytest.approx(s["mean_wheel_life_km"])
    assert v["polygon_level_mean_db"] == pytest.approx(s["polygon_level_db"]["mean"])
    assert v["polygon_level_p95_db"] == pytest.approx(s["polygon_level_db"]["p95"])
    assert v["share_self_excited"] == pytest.approx(s["share_self_excited"])
    ex = s["polygon_exposure"]
    assert v["share_km_above_watch"] == pytest.approx(ex["share_km_above_watch"])
    assert v["level_at_distance_db"] == pytest.approx(ex["level_at_distance_db"])
    assert 0.0 < ex["share_km_above_watch"] < 1.0


def test_the_summary_intervals_hold_the_summary(result):
    from fleetwear.fleet.run.metrics import summary_intervals
    from fleetwear.fleet.run.summary import modal_order
    s = result.summary
    lc = result.tables["lifecycle"].to_pandas()
    ci = summary_intervals(lc, result.events, result.config, daily_km=result.daily_km())
    v = metric_values(result_stats(result))
    shares = ci["metrics"].pop("top_decile_order_share")
    for k, (lo, hi) in ci["metrics"].items():
        if lo is not None:
            assert lo <= v[k] <= hi, k
    own = s["top_decile_orders"]["share_by_order"]
    assert set(shares) == set(own)
    for label, (lo, hi) in shares.items():             # the run's own shares lie in their intervals
        assert lo <= own[label] <= hi, label
    assert ci["metrics"]["polygon_level_p95_db"][1] > ci["metrics"]["polygon_level_p95_db"][0]
    for band, counts in s["dominant_order_by_diameter_band"].items():
        if counts:
            orders = [int(o) for o, c in counts.items() for _ in range(int(c))]
            assert modal_order(orders) in ci["modal_order_by_diameter_band"][band], band


def test_a_run_compared_with_itself(result):
    table, page = compare_runs([result, result])
    for col, *_ in METRICS:
        assert table[col + "_delta"].tolist() == [0.0, 0.0]
        assert table.loc[1, col + "_delta_ci_low"] <= 0.0 <= table.loc[1, col + "_delta_ci_high"]
    assert table["paired_with_first"].tolist() == [True, True]
    # resampled independently the interval is not degenerate, and still holds 0
    table, _ = compare_runs([result, result], paired=False)
    assert table["paired_with_first"].tolist() == [True, False]
    lo, hi = table.loc[1, "reprofilings_per_million_km_delta_ci_low"], \
        table.loc[1, "reprofilings_per_million_km_delta_ci_high"]
    assert lo < 0.0 < hi


def test_compare_deltas_intervals_and_readings(tmp_path, cfg):
    a = with_fleet(write_run(tmp_path / "baseline", cfg), cfg)
    b = with_fleet(write_run(tmp_path / "what-if", cfg, order_shift=3, reprofiled=range(0, 12)), cfg)
    table, page = compare_runs([a, b])
    assert table["reprofilings_per_million_km"].tolist() == pytest.approx([2.0, 4.0])
    assert table.loc[1, "reprofilings_per_million_km_delta"] == pytest.approx(2.0)
    lo, hi = table.loc[1, "reprofilings_per_million_km_delta_ci_low"], \
        table.loc[1, "reprofilings_per_million_km_delta_ci_high"]
    assert lo < 2.0 < hi
    assert table["paired_with_first"].tolist() == [True, True]
    again, _ = compare_runs([a, b])
    pd.testing.assert_frame_equal(table, again)                 # a fixed seed
    want = reading("reprofilings_per_million_km", "what-if", "baseline", 4.0, 2.0, 2.0, lo, hi)
    assert want.startswith("what-if reprofiles 2 times as often as baseline (4 vs 2 per wheel per 10⁶ km; "
                           "difference +2, 95 % CI ")
    assert want.endswith("; within the Monte Carlo noise, the interval contains 0).")   # lo < 0 here
    assert want in page
    # shares in %, a dB reading
    assert reading("share_self_excited", "b", "a", 0.5, 0.4, 0.1, 0.05, 0.15).startswith(
        "The share of self-excited wheel-steps of b is 10 percentage points higher than a's (50 vs 40 %")
    assert reading("polygon_level_mean_db", "b", "a", 3.0, 5.5, -2.5, -3.0, 0.5).endswith(
        "2.5 dB lower than a's (3 vs 5.5 dB re 1 µm; 95 % CI −3 to +0.5; within the Monte Carlo noise, "
        "the interval contains 0).")


def test_two_pages_in_one_folder_keep_their_own_worklists(result, tmp_path):
    a = write_report(result, tmp_path / "base.html").read_text(encoding="utf-8")
    write_report(result, tmp_path / "report.html", due_within_km=1e9)
    assert '<a href="base.worklist.csv">base.worklist.csv</a>' in a
    assert len(pd.read_csv(tmp_path / "worklist.csv")) == N_WHEELS                 # every wheel due
    assert len(pd.read_csv(tmp_path / "base.worklist.csv")) < N_WHEELS


def test_report_names_every_file_it_wrote(run_dir, tmp_path, capsys):
    import json
    import shutil

    from fleetwear.cli.main import main
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    for name in ("report.html", "worklist.csv"):
        (d / name).unlink(missing_ok=True)
    assert main(["report", str(d)]) == 0
    out = capsys.readouterr().out
    assert out.splitlines() == [f"wrote {d / 'report.html'}", f"wrote {d / 'worklist.csv'}"]
    assert main(["report", str(d), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["files"] == [str(d / "report.html"), str(d / "worklist.csv")]


def test_compare_says_when_runs_are_not_like_with_like(tmp_path, cfg, capsys):
    """A what-if of another horizon, step or growth model is named at the top of the page, in the
    CLI's output and JSON; the life sentence says how far the lives are extrapolated."""
    import json

    from fleetwear.cli.main import main
    from fleetwear.reporting.compare import unlike
    a = with_fleet(write_run(tmp_path / "base", cfg), cfg)
    other = cfg.with_overrides(horizon_km=cfg.run.horizon_km / 2)
    b = with_fleet(write_run(tmp_path / "shorter", other), other)
    assert unlike([read_run_dir(a), read_run_dir(a)]) == []
    (line,) = unlike([read_run_dir(a), read_run_dir(b)])
    assert line.startswith("shorter is not like the baseline: a horizon of") and "different spans" in line
    _, page = compare_runs([a, b])
    assert '<p class="warning"><b>Not like with like.</b> shorter is not like' in page
    assert "156 × and 78 × the simulated mileage, so the interval covers the fleet" in page
    # every extrapolated life is marked where it appears: the values and the differences tables
    assert page.count(" (extrapolated)</td>") == 2 * 2 + 2 * 2
    assert main(["compare", str(a), str(b), "--out", str(tmp_path / "cmp.html")]) == 0
    assert "warning: shorter is not like the baseline" in capsys.readouterr().out
    assert main(["compare", str(a), str(b), "--out", str(tmp_path / "cmp2.html"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["not_like_with_like"] == [line]
    import dataclasses
    watched = dataclasses.replace(cfg, maintenance=dataclasses.replace(cfg.maintenance, watch_level_db=20.0))
    c = with_fleet(write_run(tmp_path / "watched", watched), watched)
    (line,) = unlike([read_run_dir(a), read_run_dir(c)])
    assert "a watch level of 20 dB against 12 dB" in line and "horizon" not in line
    table, page = compare_runs([a, c])
    for (_, row), wl in zip(table.iterrows(), (12.0, 20.0)):
        word = "holds" if row["share_km_above_watch"] <= 0.05 else "does not hold"
        assert f"{row['run']}: the policy {word} the polygons below {wl:g} dB re 1 µm" in page


def test_nothing_of_the_users_is_overwritten(run_dir, tmp_path, capsys):
    """compare --out, report (its page and an annotated worklist) and bifurcation --out refuse to
    replace a file fleetwear did not write, in one line before any work; --force replaces it;
    a file fleetwear wrote is replaced without a word."""
    import shutil

    from fleetwear.cli.main import main
    from fleetwear.io.paths import written_by_fleetwear
    d = tmp_path / "run"
    shutil.copytree(run_dir, d)
    mine = tmp_path / "notes.html"
    mine.write_text("<html>my notes</html>")
    assert main(["compare", str(d), str(d), "--out", str(mine)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--force" in err and mine.read_text() == "<html>my notes</html>"
    assert main(["compare", str(d), str(d), "--out", str(mine), "--force"]) == 0 and written_by_fleetwear(mine)
    assert main(["compare", str(d), str(d), "--out", str(mine)]) == 0          # ours now: replaced
    # the report: once written, again unchanged; an annotated worklist is kept
    for name in ("report.html", "worklist.csv"):
        (d / name).unlink(missing_ok=True)
    assert main(["report", str(d)]) == 0 and main(["report", str(d)]) == 0
    csv = d / "worklist.csv"
    csv.write_text(csv.read_text() + "# wheel 3: checked by hand, fine\n")
    capsys.readouterr()
    assert main(["report", str(d)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "worklist.csv" in err and "changed" in err
    assert csv.read_text().endswith("fine\n")
    assert main(["report", str(d), "--force"]) == 0 and not csv.read_text().endswith("fine\n")
    # an analysis output, refused before any simulation
    table = tmp_path / "mine.parquet"
    pq.write_table(pa.table({"x": [1]}), table)
    assert main(["bifurcation", "--vary", "beta", "--from", "0.5", "--to", "1", "--out", str(table)]) == 2
    assert "--force" in capsys.readouterr().err and pq.read_table(table).column_names == ["x"]
