import json
from pathlib import Path

import pytest

from fleetwear.calibration import calibrate, evaluate, load_targets
from fleetwear.cli.main import main
from fleetwear.errors import UserInputError
from fleetwear.presets import load_preset_file

TARGETS = Path(__file__).parents[1] / "configs" / "calibration-targets.toml"


def test_shipped_calibrated_preset_meets_its_targets(calibrated):
    reports = evaluate(calibrated, load_targets(TARGETS))
    assert all(r.met for r in reports), [r for r in reports if not r.met]


def test_calibrate_from_literal_meets_all_targets(tmp_path, capsys):
    out = tmp_path / "fitted.toml"
    rc = main(["calibrate", "--preset", "dong-cao-2022", "--targets", str(TARGETS),
               "--out", str(out), "--json", "--starts", "8"])
    d = json.loads(capsys.readouterr().out)
    assert rc == 0 and d["all_met"]
    assert len(d["targets"]) == 6 and all(t["residual"] is not None for t in d["targets"])
    p = load_preset_file(out)
    assert p.name == "fitted"
    for name, (lo, hi) in d["bounds"].items():
        assert lo <= getattr(p, name) <= hi


def test_unreachable_targets_are_reported(tmp_path, literal):
    # Only ξ free: the printed friction has no Hopf window, so the Hopf targets cannot be met.
    t = tmp_path / "t.toml"
    t.write_text('[free]\ndamping_ratio_default = [0.01, 0.2]\n'
                 '[[hopf]]\nvary = "beta"\ntarget = 0.2\ntolerance = 0.02\n')
    res = calibrate(literal, load_targets(t), "x", starts=2)
    assert not res.all_met
    assert res.reports[0].met is False and "no Hopf point" in res.reports[0].detail


@pytest.mark.parametrize("text,key", [
    ('[free]\nsigma9 = [1, 2]\n[[hopf]]\nvary="beta"\ntarget=0.2\ntolerance=0.1\n', "free.sigma9"),
    ('[free]\nslip_ratio = [2, 1]\n[[hopf]]\nvary="beta"\ntarget=0.2\ntolerance=0.1\n', "free.slip_ratio"),
    ('[free]\nslip_ratio = [1e-5, 1]\n[[hopf]]\nvary="speed"\ntarget=0.2\ntolerance=0.1\n', "hopf[0].vary"),
    ('[free]\nslip_ratio = [1e-5, 1]\n', "hopf"),
])
def test_bad_targets_file(tmp_path, text, key):
    t = tmp_path / "t.toml"
    t.write_text(text)
    with pytest.raises(UserInputError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_targets(t)
