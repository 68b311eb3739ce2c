"""Running the benchmark: plan a grid, execute each run in a worker process, store it.

The modules follow a run's life: :mod:`~benchmark.run.plan` (the grid, seeds, hashes, what is
cached) -> :mod:`~benchmark.run.sweep` (locks, order, outcomes) ->
:mod:`~benchmark.run.backends` (local processes or Ray) -> :mod:`~benchmark.run.worker`
(one run's stages) -> :mod:`~benchmark.run.store` (manifests, metric rows, failure records).
:mod:`~benchmark.run.spec` holds what a run is, :mod:`~benchmark.run.procinfo` the /proc
memory accounting, :mod:`~benchmark.run.paths` where things live.
"""
