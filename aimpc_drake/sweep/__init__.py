"""Scenario sweeps: many closed loops, paired across methods, on a local pool or Dask.

Data flow: :mod:`.space` (scenarios as plain mappings) -> :mod:`.study` (tasks, resume) ->
:mod:`.engine` (executors) -> :mod:`.worker` / :mod:`.runner` (Drake diagrams built once per
worker, re-run by resetting the Context) -> :mod:`.rows` -> :mod:`.store` (Parquet, a file per
row) -> :mod:`.report`; figures in :mod:`aimpc_drake.viz.sweep_plots`, the command in
:mod:`aimpc_drake.cli.sweep`.
"""
