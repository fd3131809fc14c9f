"""Fleet dynamics engines (Dong & Cao 2022, eqs. 13-15) and their containers.

* :class:`~fleetwear.engine.taichi_engine.TaichiEngine` – the fleet engine (Taichi, CPU, f64);
* :class:`~fleetwear.engine.numpy_reference.NumpyEngine` – the same scheme in NumPy;
* :class:`~fleetwear.engine.scipy_reference.RadauReference` – ``solve_ivp(Radau)`` reference;
* :class:`~fleetwear.engine.batch.WheelBatch`, :class:`~fleetwear.engine.batch.EngineState`,
  :class:`~fleetwear.engine.batch.WindowResult` – inputs, state, outputs.

``TaichiEngine`` is imported lazily so that importing this package does not load Taichi.
"""
from .base import DEFAULT_DT_S
from .batch import EngineState, WheelBatch, WindowResult
from .numpy_reference import NumpyEngine
from .scipy_reference import RadauReference

__all__ = ["DEFAULT_DT_S", "EngineState", "NumpyEngine", "RadauReference", "TaichiEngine", "WheelBatch",
           "WindowResult"]


def __getattr__(name):
    if name == "TaichiEngine":
        from .taichi_engine import TaichiEngine
        return TaichiEngine
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
