"""Decisions from fleet runs: the best maintenance policy (:mod:`~fleetwear.decide.optimise`,
Optuna or SciPy) and which inputs matter (:mod:`~fleetwear.decide.sensitivity`, Sobol indices
by SALib), over a space file (:mod:`~fleetwear.decide.space`). See ``docs/optimise.md``."""
