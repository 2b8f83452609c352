# The exact drive error of the simulated cell (upper bracket); the cell is injected at run time.
_target_: ppps_bench.models.Oracle
