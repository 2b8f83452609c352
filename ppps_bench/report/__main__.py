"""``python -m ppps_bench.report``: build a report from tracked runs (see :mod:`.paper_reproduction`)."""

import sys

from ppps_bench.report.paper_reproduction import main

if __name__ == "__main__":
    sys.exit(main())
