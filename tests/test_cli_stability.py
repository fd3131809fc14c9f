"""CLI: stability, hopf, presets, calibrate; bad input gives one line and exit code 2."""
import json
import subprocess
import sys

import pytest

from fleetwear.cli.main import main


def run(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


def test_stability_json(capsys):
    rc, out, err = run(capsys, "stability", "--beta", "1.6", "--json")
    assert rc == 0 and err == ""
    d = json.loads(out)
    assert d["stable"] is False and d["growth_rate_per_s"] > 0
    assert 578 < d["frequency_hz"] < 591
    assert len(d["eigenvalues"]) == 3 and all(len(e) == 2 for e in d["eigenvalues"])
    rc, out, _ = run(capsys, "stability", "--speed-kmh", "27", "--json")
    assert json.loads(out)["stable"] is True


def test_hopf_json_units(capsys):
    rc, out, _ = run(capsys, "hopf", "--vary", "beta", "--load-kn", "80", "--json")
    vals = json.loads(out)["critical_values"]
    assert vals == pytest.approx([0.2, 1.8], abs=0.02)
    rc, out, _ = run(capsys, "hopf", "--vary", "load", "--beta", "1.6", "--json")
    assert json.loads(out)["critical_values"] == pytest.approx([67.0], abs=1.0)  # kN
    rc, out, _ = run(capsys, "hopf", "--vary", "damping", "--beta", "1.6", "--load-kn", "80", "--json")
    assert json.loads(out)["critical_values"] == pytest.approx([0.09], abs=0.005)


def test_presets_json(capsys):
    rc, out, _ = run(capsys, "presets", "--json")
    names = {p["name"] for p in json.loads(out)["presets"]}
    assert {"dong-cao-2022", "dong-cao-2022-calibrated"} <= names


@pytest.mark.parametrize("argv,needle", [
    (["stability", "--preset", "nope", "--beta", "1"], "--preset"),
    (["stability", "--speed-kmh", "-5"], "--speed-kmh"),
    (["stability", "--speed-kmh", "0"], "--speed-kmh"),
    (["stability", "--beta", "nan"], "--beta"),
    (["stability", "--beta", "1", "--load-kn", "0"], "--load-kn"),
    (["stability", "--beta", "1", "--load-kn", "-80"], "--load-kn"),
    (["stability", "--beta", "1", "--load-kn", "nan"], "--load-kn"),
    (["stability", "--beta", "1", "--damping-ratio", "-0.1"], "--damping-ratio"),
    (["stability", "--speed-kmh", "abc"], "--speed-kmh"),
    (["hopf", "--vary", "speed"], "--vary"),
    (["calibrate", "--targets", "/nonexistent/t.toml", "--out", "/tmp/x.toml"], "--targets"),
])
def test_bad_input_one_line_exit_2(capsys, argv, needle):
    with pytest.raises(SystemExit) if argv[-1] in ("abc", "speed") else _nullcontext() as e:
        rc = main(argv)
    out, err = capsys.readouterr()
    code = e.value.code if e is not None and hasattr(e, "value") else rc
    assert code == 2
    assert needle in err and err.count("\n") == 1 and "Traceback" not in err


class _nullcontext:
    def __enter__(self):
        return None

    def __exit__(self, *a):
        return False


@pytest.mark.parametrize("key,value", [("modal_mass_kg", "-383.0"), ("diameter_m_default", "0.0")])
def test_bad_mass_or_diameter_in_user_preset(tmp_path, capsys, calibrated, key, value):
    text = calibrated.to_toml().replace(f"{key} = {getattr(calibrated, key)!r}", f"{key} = {value}")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    rc, out, err = run(capsys, "stability", "--preset", str(path), "--beta", "1")
    assert rc == 2 and key in err and err.count("\n") == 1


def test_entry_point_no_traceback():
    r = subprocess.run([sys.executable, "-m", "fleetwear.cli.main", "stability", "--speed-kmh", "-1"],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "--speed-kmh" in r.stderr


def test_json_stdout_is_one_object_even_with_taichi():
    # Taichi prints a banner on stdout at start-up; --json must still give one JSON object
    r = subprocess.run([sys.executable, "-m", "fleetwear.cli.main", "simulate", "--speed-kmh", "288",
                        "--revolutions", "6", "--json"], capture_output=True, text=True)
    assert r.returncode == 0
    assert json.loads(r.stdout)["self_excited"] is True
