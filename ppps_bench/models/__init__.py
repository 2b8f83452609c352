"""Compensation models: each predicts the drive error Δd (N, 6) mm from poses (N, 6) [mm, deg]."""

from ppps_bench.models.reference import NoCompensation, Oracle

__all__ = ["NoCompensation", "Oracle"]
