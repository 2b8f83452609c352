"""``python -m ppps_bench.report``: build a report from tracked runs (see :mod:`.cli`)."""

import sys

from ppps_bench.report.cli import main

if __name__ == "__main__":
    sys.exit(main())
