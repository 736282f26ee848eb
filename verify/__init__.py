"""Equivalence checks: generated C against Pinocchio and the reference, fuzzing, benchmarks."""
