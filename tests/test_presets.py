import dataclasses

import pytest

from fleetwear.errors import UserInputError
from fleetwear.presets import WheelRailParameters, available_presets, load_preset, load_preset_file


@pytest.mark.parametrize("name", ["dong-cao-2022", "dong-cao-2022-calibrated"])
def test_presets_round_trip_through_toml(tmp_path, name):
    p = load_preset(name)
    path = tmp_path / f"{name}.toml"
    p.save(path)
    q = load_preset_file(path)
    assert q == p


def test_literal_preset_is_the_printed_values(literal):
    assert literal.sigma0_n_per_m == 5.07e9
    assert literal.sigma1_n_s_per_m == 3.33e5
    assert literal.sigma3_n_per_m == 4.05e6
    assert (literal.stribeck_speed_m_s, literal.stribeck_exponent) == (0.2, 0.9)
    assert (literal.mu_static, literal.mu_sliding) == (0.9, 0.7)
    assert (literal.modal_mass_kg, literal.natural_frequency_hz) == (383.0, 580.56)
    assert literal.wheel_load_n_default == 80e3 and literal.diameter_m_default == 0.92
    text = " ".join(literal.assumptions)
    for named in ("psi", "xi", "sigma2", "dz/dt"):  # the four open assumptions are named
        assert named in text


def test_presets_are_immutable(calibrated):
    with pytest.raises(dataclasses.FrozenInstanceError):
        calibrated.sigma0_n_per_m = 1.0
    assert calibrated.replace(sigma0_n_per_m=1.0).sigma0_n_per_m == 1.0


def test_both_presets_listed():
    assert {"dong-cao-2022", "dong-cao-2022-calibrated"} <= set(available_presets())


@pytest.mark.parametrize("key,value,expected", [
    ("modal_mass_kg", -1.0, "> 0"), ("diameter_m_default", 0.0, "> 0"),
    ("zdot_stiffness", "sigma9", "sigma0"), ("sigma0_n_per_m", "x", "number"),
])
def test_bad_preset_values_name_the_key(calibrated, key, value, expected):
    d = calibrated.to_dict()
    d[key] = value
    with pytest.raises(UserInputError) as e:
        WheelRailParameters.from_dict(d)
    assert key in str(e.value) and expected in str(e.value)


def test_unknown_preset_key_suggests(calibrated):
    d = calibrated.to_dict()
    d["sigma0_n_per_mm"] = 1.0
    with pytest.raises(UserInputError, match="did you mean 'sigma0_n_per_m'"):
        WheelRailParameters.from_dict(d)
