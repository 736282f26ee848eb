"""What `smcgen identify` prints: fit quality, the base parameters, what was kept from the prior."""

from __future__ import annotations

import numpy as np

from .workflow import Identification, base_table


def print_identification(ident: Identification, true: np.ndarray | None = None) -> None:
    est, model = ident.estimate, ident.model
    print(f"{ident.recording.t.size} samples of {ident.recording.path}, {est.rows} rows per joint "
          f"after filtering; {est.base.size} base parameters of {len(est.base.names)} "
          f"({len(est.base.zero)} have no effect, {len(est.base.dependent)} are regrouped); "
          f"condition number {est.condition:.3g}")
    before = ident.residual_rms(est.prior)
    after = ident.residual_rms(est.theta)
    print(f"{'joint':>22} {'RMS tau':>9} {'residual, prior':>16} {'identified':>11} "
          f"{'sigma (weights)':>16}")
    rms = np.sqrt(np.mean(ident.samples.tau**2, axis=0))
    for j, r, b, a, s in zip(model.joints, rms, before, after, est.sigma_joint, strict=True):
        print(f"{j.name:>22} {r:>9.4f} {b:>16.4f} {a:>11.4f} {s:>16.4f}")
    rows = base_table(ident, true)
    head = f"{'prior':>10} {'identified':>11} {'std':>9}"
    if true is not None:
        head += f" {'true':>10}"
    print(f"{head}  base parameter")
    for row in rows:  # the expression last and whole: a cut one names nothing
        line = f"{row['prior']:>10.4g} {row['identified']:>11.4g} {row['std']:>9.2g}"
        if true is not None:
            line += f" {row['true']:>10.4g}"
        print(f"{line}  {row['beta']}")
    if est.held:
        from .estimate import PRIOR_SPREAD

        names = est.base.expressions()
        print(f"{len(est.held)} direction{'s' if len(est.held) > 1 else ''} the data barely "
              f"see, held near the prior (each base parameter trusted to {PRIOR_SPREAD:.0%} of "
              "its typical size), weakest first:")
        for h in est.held:
            print(f"  {h.describe(names)}")
    status = est.status()
    moved = [n for n, s in zip(est.base.names, status, strict=True) if s == "moved"]
    print(f"full parameters: {status.count('identified')} head a base parameter, "
          f"{status.count('prior')} keep the prior's value (not identifiable), {len(moved)} "
          f"moved from the prior for physical consistency"
          + (f" ({', '.join(moved[:8])}{' ...' if len(moved) > 8 else ''})" if moved else ""))
