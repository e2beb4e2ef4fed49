"""Parameter studies on Dask (issue 5): study files, sweep expansion, execution, statistics, figures.

- :mod:`.schema`   the strict study-file schema and its expansion into (point, realisation) tasks
- :mod:`.worker`   what runs on a Dask worker (one batch of runs -> table rows)
- :mod:`.execute`  cluster set-up, submission, the append-only results journal, resume
- :mod:`.stats`    per-point means with 95 % confidence intervals, critical point, minima
- :mod:`.figures`  PNG figures in the style of the seed paper

The command line is :mod:`mbsrail.commands.study` (``mbsrail study``).
"""
