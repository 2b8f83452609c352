"""``python -m ppps_bench``: the Hydra experiment CLI (see :mod:`ppps_bench.pipeline.cli`)."""

from ppps_bench.pipeline.cli import main

if __name__ == "__main__":
    main()
