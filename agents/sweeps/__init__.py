"""The paper's sweeps: a run of a fixed open-loop policy (:mod:`.run`), a sweep of runs
(:mod:`.sweep`, local processes or Dask), the metrics of a run, the figures, the reproduction
report, the demo and the basal-rule study.
"""
