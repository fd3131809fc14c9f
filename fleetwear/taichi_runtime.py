"""The one place that initialises Taichi (``ti.init``), once per process.

:func:`init` runs it lazily before the first kernel (a second ``ti.init`` crashes the process): f64,
the offline cache on, ``fast_math`` off. :func:`console` comes first in programs that redirect
``sys.stdout`` (Taichi would take them for a graphical shell). The settings, the threads and why:
``docs/api.md``, "Taichi".
"""
from __future__ import annotations

import os
import tempfile
import threading

ENV_THREADS = "FLEETWEAR_THREADS"
MAX_THREADS = 1024
"""The most threads fleetwear accepts (``$FLEETWEAR_THREADS``, ``threads``, ``run.threads``); a
request above the CPUs this process may use gets those CPUs (more threads buy nothing)."""
ENV_PYBUF = "TI_ENABLE_PYBUF"
"""Taichi's switch for its graphical-shell print buffer, read once when Taichi is imported."""

ENV_CACHE_HOME = "XDG_CACHE_HOME"
"""Where Taichi keeps its cache (``$XDG_CACHE_HOME/taichi``, else ``$HOME/.cache/taichi``)."""

_lock = threading.Lock()
_active: dict | None = None  # {"arch": str, "threads": int} once initialised


def _writable_dir(path: str) -> bool:
    try:
        os.makedirs(path, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".fleetwear-probe-", dir=path)
        os.close(fd)
        os.unlink(probe)
        return True
    except OSError:
        return False


def give_taichi_a_cache() -> str | None:
    """Point ``$XDG_CACHE_HOME`` at a private temporary folder when Taichi could not write its cache:
    without ``$HOME`` Taichi aborts in C++ as it is imported, with an unwritable one it crashes at exit.
    ``fleetwear.engine`` calls it before its modules import Taichi, and :func:`init` before it does;
    returns the folder it set, or None when the environment's serves."""
    base = os.environ.get(ENV_CACHE_HOME) or (os.path.join(os.environ["HOME"], ".cache") if os.environ.get("HOME")
                                              else None)
    if base and _writable_dir(os.path.join(base, "taichi")):
        return None
    uid = os.getuid() if hasattr(os, "getuid") else 0
    folder = os.path.join(tempfile.gettempdir(), f"fleetwear-cache-{uid}")
    if not (_writable_dir(os.path.join(folder, "taichi")) and os.stat(folder).st_uid == uid):   # not another's
        folder = tempfile.mkdtemp(prefix="fleetwear-cache-")
    os.environ[ENV_CACHE_HOME] = folder
    return folder


def console() -> None:
    """Tell Taichi, before it is imported, that this process is a console program, so that a
    redirected ``sys.stdout`` is not taken for a graphical shell (no "Graphical python shell
    detected" line, no buffer popped after every kernel call). fleetwear's kernels print
    nothing; a kernel ``print`` would go to the process's stdout. ``$TI_ENABLE_PYBUF``, when
    set, wins. Without effect once Taichi is imported."""
    os.environ.setdefault(ENV_PYBUF, "0")


def _requested_threads(threads) -> int:
    if threads is None:
        env = os.environ.get(ENV_THREADS, "").strip()
        if env:
            threads = env
    if threads is None:
        return available_cpus()
    try:
        n = int(threads)
    except (TypeError, ValueError):
        n = 0
    if not 1 <= n <= MAX_THREADS or str(threads).strip() not in (str(n), f"{n}.0"):
        raise ValueError(f"{ENV_THREADS} / threads: got {threads!r}, expected an integer in 1..{MAX_THREADS}")
    return min(n, available_cpus())


def available_cpus() -> int:
    """The CPUs this process may run on (its affinity mask where the OS has one)."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:            # not Linux
        return os.cpu_count() or 1


def init(threads: int | None = None, arch: str = "cpu"):
    """Initialise Taichi once for this process and return the ``taichi`` module.

    Parameters
    ----------
    threads : int, optional
        CPU threads for parallel loops; default ``$FLEETWEAR_THREADS`` or all cores.
    arch : {"cpu", "gpu", "cuda", "vulkan"}
        Taichi backend. The engine is written and tested for ``"cpu"``.

    A second call is a no-op when its arguments agree with (or leave unset) the active
    settings, and raises ``RuntimeError`` when they ask for different ones: Taichi cannot be
    re-initialised safely inside one process (start a new process instead).
    """
    global _active
    give_taichi_a_cache()
    import taichi as ti

    with _lock:
        if _active is not None:
            if threads is not None and _requested_threads(threads) != _active["threads"]:
                raise RuntimeError(
                    f"Taichi is already initialised with {_active['threads']} threads in this process; "
                    f"cannot switch to {threads} (run a new process, e.g. with {ENV_THREADS}={threads})")
            if arch != _active["arch"]:
                raise RuntimeError(f"Taichi is already initialised on arch {_active['arch']!r}; cannot switch to {arch!r}")
            return ti
        if _taichi_running(ti):
            # someone called ti.init directly (a script, a debugging session): adopt it
            cfg = ti.lang.impl.current_cfg()
            _active = {"arch": arch, "threads": int(cfg.cpu_max_num_threads)}
            return ti
        n = _requested_threads(threads)
        archs = {"cpu": ti.cpu, "gpu": ti.gpu, "cuda": ti.cuda, "vulkan": ti.vulkan}
        if arch not in archs:
            raise ValueError(f"arch: got {arch!r}, expected one of {', '.join(archs)}")
        _lean_source_positions()
        ti.init(arch=archs[arch], default_fp=ti.f64, cpu_max_num_threads=n, offline_cache=True,
                log_level=ti.WARN, fast_math=False)
        _active = {"arch": arch, "threads": n}
        return ti


def _lean_source_positions() -> None:
    """Give Taichi's AST transformer a cheap source position for every node: file, line and
    function, without the caret drawing of the source line that it renders (TextWrapper)
    for each of the ~45,000 nodes it visits. That drawing was half of each kernel's
    per-process compile time (~0.5 of ~1 s, ``docs/performance.md``); error messages keep the
    file and line. Only Taichi 1.7's ``ASTTransformerContext.get_pos_info`` is replaced."""
    try:
        import taichi as ti
        from taichi.lang.ast import ast_transformer_utils as utils
    except ImportError:                 # pragma: no cover - Taichi is a dependency
        return
    ctx = getattr(utils, "ASTTransformerContext", None)
    if ti.__version__[:2] != (1, 7) or ctx is None or getattr(ctx, "_fleetwear_lean", False):
        return

    def get_pos_info(self, node):
        return f'File "{self.file}", line {node.lineno + self.lineno_offset}, in {self.func.func.__name__}:\n'

    ctx.get_pos_info = get_pos_info
    ctx._fleetwear_lean = True


def _taichi_running(ti) -> bool:
    try:
        return ti.lang.impl.get_runtime().prog is not None
    except Exception:  # pragma: no cover - private API moved
        return False


def active_threads() -> int | None:
    """CPU threads Taichi runs with, or None before :func:`init`."""
    return None if _active is None else _active["threads"]


def is_initialised() -> bool:
    """Whether :func:`init` has run in this process."""
    return _active is not None
