"""Benchmark of the fleet dynamics engines and their peers: ``fleetwear bench`` (``make bench``).

:func:`run_benchmark` times what a :class:`BenchmarkPlan` says (:data:`QUICK`: the smoke test) and
returns ONE JSON-ready object; :func:`run_benchmark_quietly` keeps Taichi's banners off stdout;
:func:`fleet_step_cost` times a closed-loop fleet step. What is timed and how, and the object's
layout: ``docs/performance.md``, "The JSON object".
"""
from .growth import fleet_step_cost
from .runner import QUICK, BenchmarkPlan, run_benchmark, run_benchmark_quietly

__all__ = ["QUICK", "BenchmarkPlan", "fleet_step_cost", "run_benchmark", "run_benchmark_quietly"]
