"""Building blocks of ``python -m ppps_bench.report``: choosing runs, statistics, tables, figures.

* :mod:`.cli` parses the options, picks the sweeps and writes ``<out>/<name>/index.md``;
* :mod:`.runs` reads the children of one sweep per cell preset and their artifacts;
* :mod:`.statistics` summarizes and tests logged metrics over seeds (Friedman, Nemenyi,
  Wilcoxon with Holm's correction);
* :mod:`.tables` and :mod:`.figures` hold every table and figure, :mod:`.markdown` the Markdown;
* :mod:`.paper_reproduction` and :mod:`.benchmark` are the two reports' sections.
"""
