"""`blockflow sweep`: one graph run many times with varied parameters, on Dask (issue 14).

- plan: what varies (`--vary PATH=SPEC`, a sweep file) → the list of runs, each a dict of
  overrides (the `--set` paths of `blockflow.load.load`).
- files: the graph's files as text (every file it names), and their copy on a worker.
- task: one run on a worker: one simulation → one row (status, message, metrics).
- results: the rows as a Parquet dataset (a folder of part files), resumable.
- engine: the runs on a Dask cluster (a LocalCluster, or one at `--scheduler`).
- plot: a heat map, a line or a histogram of a metric.
- command: the `blockflow sweep` subcommand.
"""
