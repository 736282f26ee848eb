"""Bounds on every size that comes from an option or a file, checked before anything is
allocated: a typo (`--period 1e9`, `rest = 1e9`) is one line and exit 2, not TiB of memory."""

from __future__ import annotations

import math

from .errors import ModelError

# Samples of one run or trajectory: 1.1 h at 2 kHz. The closed loop logs ~6 arrays of n
# doubles per sample (2.4 GB at 7 joints), the excitation 4.
MAX_SAMPLES = 8_000_000
MIN_SAMPLES = 20  # a shorter run measures nothing (10 ms at 2 kHz)
MAX_HARMONICS = 50  # of an excitation's Fourier series: far above any useful band
MAX_RUNS = 1_000_000  # draws of one campaign (one row each)
MAX_SUBSTEPS = 1000  # integration steps per sample: td / 1000 is far below any encoder count


def check_samples(file: str, field: str, seconds: float, td: float) -> int:
    """The number of samples `seconds` at the period `td` makes, or a `ModelError`."""
    count = seconds / td if td > 0 else math.inf
    if not (math.isfinite(count) and count <= MAX_SAMPLES):
        raise ModelError(file, field, f"{seconds:g} s is {count:.3g} samples at {td:g} s: at "
                         f"most {MAX_SAMPLES:,} ({MAX_SAMPLES * td / 3600:.3g} h) per run")
    if round(count) < MIN_SAMPLES:  # an error, a force or an instruction count of one sample
        raise ModelError(file, field, f"{seconds:g} s is {round(count)} samples at {td:g} s: "
                         f"at least {MIN_SAMPLES} ({MIN_SAMPLES * td:g} s), or a run measures "
                         "nothing")
    return round(count)


def check_count(file: str, field: str, value: int, limit: int, what: str) -> int:
    if not 0 < value <= limit:
        raise ModelError(file, field, f"{value:,} {what}: at most {limit:,}")
    return value
