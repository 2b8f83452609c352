# No compensation: the uncompensated mechanism (lower bracket of every result).
_target_: ppps_bench.models.NoCompensation
