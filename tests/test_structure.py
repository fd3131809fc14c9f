"""The package's shape (docs/architecture.md): imports run one way only, one concept per module."""
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
MAX_MODULE_LINES = 400


def test_import_contracts_hold():
    """The import-linter contracts of pyproject.toml: the layers, and no cycle in any package."""
    exe = shutil.which("lint-imports", path=str(Path(sys.executable).parent))
    if exe is None:
        pytest.fail("lint-imports is not installed (it is in the test extra: pip install -e '.[test]')")
    out = subprocess.run([exe], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-2000:]
    assert "0 broken" in out.stdout


def test_every_module_names_its_one_concept():
    """One concept per module: each module says which in its docstring's first line. A module
    over :data:`MAX_MODULE_LINES` lines only warns (split it along a concept, not to meet a count)."""
    import ast
    import warnings
    unnamed, long = [], {}
    for p in sorted((ROOT / "fleetwear").rglob("*.py")):
        text = p.read_text(encoding="utf-8")
        doc = ast.get_docstring(ast.parse(text))
        if not doc or not doc.strip().splitlines()[0].strip():
            unnamed.append(str(p.relative_to(ROOT)))
        if len(text.splitlines()) > MAX_MODULE_LINES:
            long[str(p.relative_to(ROOT))] = len(text.splitlines())
    assert unnamed == [], f"modules without a docstring naming their concept: {unnamed}"
    if long:
        warnings.warn(f"modules over {MAX_MODULE_LINES} lines (one concept each?): {long}", UserWarning)


def test_the_call_from_run_to_the_kernel_enters_each_package_once(monkeypatch, tmp_path):
    """Following ``fleetwear.run``'s config down to the kernel launches (the closed loop's, which
    builds the trajectory tables, and the tables' march), the stack passes through each package of
    fleetwear once: no package is left and entered again on the way down."""
    import inspect

    import fleetwear as fw
    from fleetwear.engine import table_kernel, taichi_engine
    stacks = {"closed loop": [], "table march": []}

    def spy(module, name, kind):
        launch = getattr(module, name)

        def spied(*args):
            names, frame = [], inspect.currentframe()
            while frame is not None:      # a frame walk: inspect.stack() reads every source file
                names.append(frame.f_globals.get("__name__", ""))
                frame = frame.f_back
            stacks[kind].append(names)
            return launch(*args)
        monkeypatch.setattr(module, name, spied)

    spy(taichi_engine, "advance_kernel", "closed loop")
    spy(table_kernel, "march_kernel", "table march")
    monkeypatch.setenv("FLEETWEAR_CACHE", str(tmp_path / "cache"))     # empty: the run builds its tables
    # wheels just reprofiled (no initial_age_km): the tables then cover the one step of the
    # horizon, not the 30 steps a mixed-age fleet's starting profiles need; the path is the same
    import tomllib
    raw = tomllib.loads((ROOT / "configs" / "crh3-fleet.toml").read_text(encoding="utf-8"))
    del raw["fleet"]["initial_age_km"]
    cfg = fw.load_config(raw, wheels=1, horizon_km=10_000.0)
    fw.run(cfg, out=tmp_path / "run", progress=False, write_report=False)
    assert all(stacks.values()), {k: len(v) for k, v in stacks.items()}
    for names in stacks["closed loop"] + stacks["table march"]:
        down = [n.split(".")[1] if n.count(".") else n for n in reversed(names) if n.startswith("fleetwear.")]
        packages = [p for i, p in enumerate(down) if i == 0 or p != down[i - 1]]
        assert packages == ["api", "fleet", "growth", "engine"], packages


def _modules():
    import ast
    for p in sorted((ROOT / "fleetwear").rglob("*.py")):
        yield p.relative_to(ROOT).as_posix(), p.read_text(encoding="utf-8"), ast.parse(p.read_text(encoding="utf-8"))


def _project_imports(tree, path):
    """(module, name, asname) of every ``from <fleetwear module> import name [as asname]``."""
    import ast
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.level > 0 or (node.module or "").startswith("fleetwear")):
            for a in node.names:
                yield node.module or ".", a.name, a.asname
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("fleetwear"):
                    yield a.name, a.name, a.asname


def test_no_function_takes_more_than_15_parameters():
    import ast
    wide = []
    for path, _, tree in _modules():
        for n in ast.walk(tree):
            if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)):
                a = n.args
                k = len(a.posonlyargs) + len(a.args) + len(a.kwonlyargs) + (a.vararg is not None) + (a.kwarg is not None)
                if k > 15:
                    wide.append(f"{path}:{n.lineno} {n.name} ({k})")
    assert wide == []


def test_names_are_imported_from_their_home_under_their_own_name():
    """No project name under an alias, no underscore name across modules, and no
    ``noqa: F401`` re-export (the two left are the package's public ``CITATION``/``__version__``
    and the optional-dependency probe of the Numba peer)."""
    aliased, private = [], []
    for path, text, tree in _modules():
        for module, name, asname in _project_imports(tree, path):
            if asname is not None and asname != name:
                aliased.append(f"{path}: {name} as {asname}")
            if name.startswith("_") and not name.startswith("__"):
                private.append(f"{path}: {module}.{name}")
    assert aliased == [] and private == [], (aliased, private)
    reexports = [f"{path}:{i + 1}" for path, text, _ in _modules()
                 for i, line in enumerate(text.splitlines()) if "noqa: F401" in line]
    assert [r.split(":")[0] for r in reexports] == ["fleetwear/__init__.py", "fleetwear/engine/numba_peer.py"], reexports


def test_no_command_line_flag_outside_the_cli():
    """The core names parameters; only ``cli/`` knows their flags (``cli.flags``)."""
    import re
    flag = re.compile(r"[\"'`]--[a-z]")
    found = [f"{path}:{i + 1}" for path, text, _ in _modules() if not path.startswith("fleetwear/cli/")
             for i, line in enumerate(text.splitlines()) if flag.search(line)]
    assert found == []
