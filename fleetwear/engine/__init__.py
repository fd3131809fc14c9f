"""Fleet dynamics engines (Dong & Cao 2022, eqs. 13-15) and their containers.

* :class:`~fleetwear.engine.taichi_engine.TaichiEngine` – the fleet engine (Taichi, CPU, f64);
* :class:`~fleetwear.engine.numpy_reference.NumpyEngine` – the same scheme in NumPy;
* :class:`~fleetwear.engine.scipy_reference.RadauReference` – ``solve_ivp(Radau)`` reference;
* :class:`~fleetwear.engine.numba_peer.NumbaPeer` – the plain window in Numba, the benchmark's peer
  (not imported here: it needs the optional ``numba``);
* :class:`~fleetwear.engine.batch.WheelBatch`, :class:`~fleetwear.engine.batch.EngineState`,
  :class:`~fleetwear.engine.batch.WindowResult` – inputs, state, outputs.

``TaichiEngine`` and ``RadauReference`` are imported lazily, so that importing this package loads
neither Taichi nor ``scipy.integrate`` (0.2 s of a fleet run's start-up).
"""
from .. import taichi_runtime
from .base import DEFAULT_DT_S
from .batch import EngineState, WheelBatch, WindowResult
from .numpy_reference import NumpyEngine

taichi_runtime.give_taichi_a_cache()       # before any module here imports Taichi

__all__ = ["DEFAULT_DT_S", "EngineState", "NumpyEngine", "RadauReference", "TaichiEngine", "WheelBatch",
           "WindowResult"]


def __getattr__(name):
    if name == "TaichiEngine":
        from .taichi_engine import TaichiEngine
        return TaichiEngine
    if name == "RadauReference":
        from .scipy_reference import RadauReference
        return RadauReference
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
