"""Matplotlib figures, drawn on :class:`matplotlib.figure.Figure` objects with their own Agg
canvas: no pyplot, no window, and importing or calling them leaves matplotlib's global state
(the backend chosen with ``matplotlib.use``, pyplot's figure list) as it was.

* :mod:`fleetwear.plots.polar` - wheel polygons: polar profile and order spectrum.
* :mod:`fleetwear.plots.stability` - stability critical curves.
* :mod:`fleetwear.plots.dynamics` - time histories, phase portraits, spectra, bifurcations.
* :mod:`fleetwear.plots.growth` - the growth-rate map.
* :mod:`fleetwear.plots.fleet` - figures of a fleet run (the run report).

Modules here import only :mod:`fleetwear.physics` and :mod:`fleetwear.errors`, never
:mod:`fleetwear.analysis`, :mod:`fleetwear.fleet`, :mod:`fleetwear.reporting` or :mod:`fleetwear.cli`.
"""
