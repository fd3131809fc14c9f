"""Matplotlib figures (Agg backend; nothing is ever shown on screen).

* :mod:`fleetwear.plots.polar` - wheel polygons: polar profile and order spectrum.
* :mod:`fleetwear.plots.stability` - stability critical curves.
"""
