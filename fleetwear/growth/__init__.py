"""Polygon growth over mileage: the growth models (:mod:`.models`), their numerics
(:mod:`.numerics`), the dynamics window each step measures (:mod:`.window`, :mod:`.window_length`)
and the march of the profile (:mod:`.march`, with its R-linear pairs in :mod:`.conjugate`).
See ``docs/wear.md``."""
