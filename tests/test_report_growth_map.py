"""The growth-rate map (`fleetwear growth-map`) read back and drawn in a run's report."""
import numpy as np
import pytest
from fleet_cases import SHARD_TOML

import fleetwear
from fleetwear.analysis.growth_map import GrowthMap, growth_map
from fleetwear.cli.main import main
from fleetwear.io.analysis import read_growth_map, write_growth_map

pytestmark = pytest.mark.filterwarnings("ignore:Taichi already runs")


def test_the_report_draws_a_growth_map_read_back_from_its_parquet(tmp_path, calibrated, capsys):
    gm = growth_map(calibrated, [300.0], [875.0], n_orders=24)
    write_growth_map(tmp_path / "gm.parquet", gm, calibrated, {})
    df, probe = read_growth_map(tmp_path / "gm.parquet")
    back = GrowthMap.from_frame(df, probe)
    np.testing.assert_array_equal(back.growth_per_10000km, gm.growth_per_10000km)
    np.testing.assert_array_equal(back.line_hz, gm.line_hz)
    assert back.probe_um == gm.probe_um and back.orders.tolist() == list(range(1, 25))
    run = tmp_path / "run"
    cfg = fleetwear.fleet.parse_config(SHARD_TOML.replace("horizon_km = 40000.0", "horizon_km = 10000.0"), name="gm")
    fleetwear.run(cfg, run, progress=False)
    assert main(["report", str(run), "--growth-map", str(tmp_path / "gm.parquet")]) == 0
    page = (run / "report.html").read_text(encoding="utf-8")
    assert "<h2>Growth-rate map</h2>" in page and "gm.parquet" in page
    (tmp_path / "bad.parquet").write_text("not parquet")
    assert main(["report", str(run), "--growth-map", str(tmp_path / "bad.parquet")]) == 2
    assert "bad.parquet" in capsys.readouterr().err


def test_a_file_that_is_no_growth_map_gets_one_plain_line(tmp_path):
    """The line names what was expected once ("a growth map written by `fleetwear growth-map`"),
    not with "written by `fleetwear run`" appended to it."""
    from fleetwear.errors import UserInputError
    from fleetwear.io.analysis import read_growth_map
    bad = tmp_path / "map.parquet"
    bad.write_bytes(b"not parquet")
    with pytest.raises(UserInputError) as info:
        read_growth_map(bad)
    assert str(info.value).count("written by") == 1 and "growth-map" in str(info.value)
