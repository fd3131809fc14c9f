"""What the CLI prints besides its result: no Taichi noise on stdout or stderr, help text for
every option without raw reStructuredText, progress bars on stderr only where it is a terminal,
and ``simulate --plot-prefix`` writing the three figures it promises."""
import argparse
import io
import json
import os
import subprocess
import sys

import pytest

from fleetwear.cli.main import build_parser, main

SIMULATE = ["simulate", "--speed-kmh", "300", "--revolutions", "4", "--distance-km", "10000"]


def _env():
    env = dict(os.environ, MPLBACKEND="Agg")
    env.pop("TI_ENABLE_PYBUF", None)  # an in-process main() of another test sets it: test the CLI's own
    return env


@pytest.fixture(scope="module")
def simulated(tmp_path_factory):
    """One ``fleetwear simulate --json --plot-prefix`` in a subprocess: (result, prefix)."""
    prefix = tmp_path_factory.mktemp("simulate") / "w300"
    r = subprocess.run([sys.executable, "-m", "fleetwear", *SIMULATE, "--json", "--plot-prefix", str(prefix)],
                       capture_output=True, text=True, timeout=300, env=_env())
    return r, prefix


def test_simulate_json_is_one_object_and_taichi_is_quiet(simulated):
    r, _ = simulated
    assert r.returncode == 0, r.stderr[-3000:]
    assert r.stdout.count("\n") == 1, r.stdout[:500]        # one line: the JSON object
    obj = json.loads(r.stdout)
    assert isinstance(obj, dict) and obj["speed_kmh"] == 300.0
    assert "Graphical python shell" not in r.stderr + r.stdout
    assert "[Taichi]" not in r.stdout                       # the banner goes to stderr


def test_simulate_plot_prefix_writes_its_three_figures(simulated):
    r, prefix = simulated
    assert r.returncode == 0, r.stderr[-3000:]
    for kind in ("time", "spectrum", "polar"):
        png = prefix.parent / f"{prefix.name}_{kind}.png"
        assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", png


def test_plain_stability_prints_no_taichi_noise():
    r = subprocess.run([sys.executable, "-m", "fleetwear", "stability", "--speed-kmh", "288"],
                       capture_output=True, text=True, timeout=120, env=_env())
    assert r.returncode == 0, r.stderr
    assert "Graphical python shell" not in r.stdout + r.stderr
    assert r.stdout.startswith("dong-cao-2022-calibrated at 288 km/h")


def _subparsers(parser):
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            yield from action.choices.items()


RST = ("``", ":func:", ":mod:", ":class:", ":data:", ":meth:")


def test_every_option_has_plain_help():
    parser = build_parser()
    assert not any(m in (parser.description or "") for m in RST), parser.description
    commands = dict(_subparsers(parser))
    assert {"paper", "calibrate", "demo", "bench", "simulate"} <= set(commands)
    missing, raw = [], []
    for name, sub in commands.items():
        if any(m in (sub.description or "") for m in RST):
            raw.append((name, "description", sub.description))
        for action in sub._actions:
            if "-h" in action.option_strings:
                continue
            what = (name, "/".join(action.option_strings) or action.dest)
            if not (action.help or "").strip():
                missing.append(what)
            elif any(m in action.help for m in RST):
                raw.append((*what, action.help))
    assert not missing, f"options without help: {missing}"
    assert not raw, f"raw reStructuredText in --help: {raw}"


def test_every_help_page_renders():
    for name, sub in _subparsers(build_parser()):
        text = sub.format_help()          # a bad %-format in a help string raises here
        assert "``" not in text, name


def test_bench_help_is_plain(capsys):
    from fleetwear.cli.main import main
    with pytest.raises(SystemExit) as exc:
        main(["bench", "--help"])
    assert exc.value.code == 0
    text = capsys.readouterr().out
    assert "parameter preset" in text and "--no-per-core" in text and "``" not in text


class _TTY(io.StringIO):
    def isatty(self):
        return True


def test_paper_progress_bar_only_when_asked_and_on_a_terminal(tmp_path, monkeypatch, calibrated):
    from fleetwear.analysis import paper
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    paper.reproduce(calibrated, tmp_path / "a", only=["fig4"])          # library default: off
    assert tty.getvalue() == ""
    paper.reproduce(calibrated, tmp_path / "b", only=["fig4"], progress=True)
    assert "paper" in tty.getvalue() and "1/1" in tty.getvalue()
    pipe = io.StringIO()                                                  # not a terminal: off
    monkeypatch.setattr(sys, "stderr", pipe)
    paper.reproduce(calibrated, tmp_path / "c", only=["fig4"], progress=True)
    assert pipe.getvalue() == ""


def test_calibrate_progress_bar(tmp_path, monkeypatch, literal):
    from fleetwear.calibration import calibrate, load_targets
    t = tmp_path / "t.toml"
    t.write_text('[free]\ndamping_ratio_default = [0.01, 0.2]\n'
                 '[[hopf]]\nvary = "beta"\ntarget = 0.2\ntolerance = 0.02\n')
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    res = calibrate(literal, load_targets(t), "x", starts=2, progress=True)
    assert res.starts == 2
    assert "calibrate" in tty.getvalue() and "2/2" in tty.getvalue()


def test_demo_json_stays_one_object_with_its_progress_bar(tmp_path, monkeypatch, capsys):
    tty = _TTY()
    monkeypatch.setattr(sys, "stderr", tty)
    rc = main(["demo", "--out", str(tmp_path / "demo"), "--no-paper", "--no-fleet", "--json"])
    assert rc == 0
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "hopf_beta" in json.loads(out)
    assert "demo" in tty.getvalue() and "1/1" in tty.getvalue()
    assert not tty.getvalue().lstrip("\r").startswith("{")
