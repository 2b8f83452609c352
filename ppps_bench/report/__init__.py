"""Building blocks of ``python -m ppps_bench.report``: loading runs, tables, figures, Markdown.

* :mod:`.runs` reads FINISHED multirun children and their artifacts from an MLflow store;
* :mod:`.tables` summarizes logged metrics (median [IQR] over seeds, Wilcoxon tests, Table 2);
* :mod:`.plots` draws the report's figures (paper Figs. 4, 5, 12, 14; 11 and 13 come from
  :mod:`ppps_bench.figures`);
* :mod:`.markdown` formats tables and text for ``index.md``.
"""
