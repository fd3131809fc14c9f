"""A fleet run: shards stepped through mileage (:mod:`.simulate`, :mod:`.shards`, :mod:`.stepper`),
the draws (:mod:`.sampling`), maintenance, the run directory (:mod:`.rundir`), the summary and
its metrics, and Dask (:mod:`.distributed`). See ``docs/architecture.md``."""
