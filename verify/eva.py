"""Absence of run-time errors in a generated folder, proved by Frama-C's Eva (abstract
interpretation: every execution the harness allows, not a sample of them).

The harness is written from `<robot>_layout.json`, so it calls exactly the entry points the
folder holds (a firmware folder of the controller's kernels is analysed as it is). Two kinds of
caller are modelled:

- *initialised*: the default gains with any law of the set and either estimator, a state made by
  `init` at any position of the box below, then `step` (measured or estimated velocity), `reset`
  and `set_gains`; every dynamics kernel on the same box;
- *any bits*: a state, gains, positions and references of arbitrary bytes (stack garbage, a
  corrupted copy, NaN and infinity included) given to `step`, `reset`, `set_gains` and `init`.

Floating-point NaN and infinity are values here, not alarms (`-warn-special-float none`): the
controller's contract is to detect them (a test on the exponent bits) and refuse the sample, so
what must be proved is that no execution reaches undefined behaviour on the way. Alarms that
remain are invalid memory accesses, reads of uninitialised memory, signed overflow, integer
division by zero, invalid shifts and casts: the check requires none.
"""

from __future__ import annotations

import csv
import json
import math
import re
import shutil
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

# The box the initialised caller's inputs range over; any-bits callers cover everything else.
# Positions: two turns either way (a prismatic joint: +-2 pi metres, beyond any stroke);
# velocities, accelerations and the reference's derivatives: an order of magnitude beyond
# what the exoskeleton's drives or the paper's trajectories reach.
BOX = {"q": math.tau, "qd": 20.0, "qdd": 1000.0, "ref.q": math.tau, "ref.qd": 20.0,
       "ref.qdd": 1000.0, "ref.qddd": 1.0e5}
# -eva-split-return full is part of what is proved: it keeps each function's returns apart by
# value, so init's refused returns (the state untouched) do not merge with its successful one
# (the state written). Merged (auto), Eva cannot prove the state's fields initialised at step.
OPTIONS = ("-eva", "-eva-precision", "2", "-eva-split-return", "full",
           "-warn-special-float", "none", "-eva-print-callstacks")
# The data models analysed: the host's (LP64) and the 32-bit targets' (ILP32: int, long and
# pointers of 32 bits, as on Cortex-M and rv32).
MACHDEPS = {"lp64": "x86_64", "ilp32": "x86_32"}
_SHOW = re.compile(r"Frama_C_show_each_(\w+):\s*(.*)")


def available() -> bool:
    return shutil.which("frama-c") is not None


@dataclass
class Alarm:
    file: str
    line: int
    function: str
    kind: str
    status: str
    text: str

    def __str__(self) -> str:
        return (f"{self.file}:{self.line} in {self.function}: {self.kind} ({self.status}): "
                f"{self.text}")


@dataclass
class EvaReport:
    robot: str
    precision: str
    entry_points: list[str]
    alarms: list[Alarm]
    shown: dict[str, list[str]] = field(default_factory=dict)
    analysed: str = ""
    seconds: float = 0.0

    @property
    def ok(self) -> bool:
        return not self.alarms

    def tau_bounds(self) -> list[tuple[float, float, bool]]:
        """Per joint, what Eva proves of tau after a step from an initialised state: (low, high,
        NaN possible)."""
        return [_interval(v.split(",")[1]) for v in self.shown.get("tau", [])]

    def tau_bounds_any_gains(self) -> list[tuple[float, float, bool]]:
        """Per joint, what Eva proves of tau after a step from a state init made with any gains
        it accepts."""
        return [_interval(v.split(",")[1]) for v in self.shown.get("tau_any_gains", [])]

    def statuses(self, caller: str) -> set[int]:
        values: set[int] = set()
        for v in self.shown.get(f"status_{caller}", []):
            values |= {int(x) for x in re.findall(r"-?\d+", v.split("}")[0])}
        return values

    def kernel_bounds(self) -> dict[str, tuple[float, float, bool]]:
        """Per kernel, the hull of what Eva proves of its outputs on the box."""
        out: dict[str, tuple[float, float, bool]] = {}
        for v in self.shown.get("kernel", []):
            name, _, interval = v.partition(",")
            name = name.strip().strip("{}").strip().strip('"')
            lo, hi, nan = _interval(interval)
            if name in out:
                lo, hi, nan = min(lo, out[name][0]), max(hi, out[name][1]), nan or out[name][2]
            out[name] = (lo, hi, nan)
        return out


def _interval(text: str) -> tuple[float, float, bool]:
    text = text.strip()
    nan = "NaN" in text
    if "[" in text:
        lo, hi = text[text.index("[") + 1: text.index("]")].split("..")
        return float(lo), float(hi), nan
    numbers = [float(x) for x in re.findall(r"[-+]?(?:\d+\.?\d*(?:e[-+]?\d+)?|inf)", text)]
    return (min(numbers), max(numbers), nan) if numbers else (math.nan, math.nan, nan)


def _kernels(layout: dict) -> dict[str, dict]:
    return dict(layout.get("kernels", {}))


def harness(layout: dict) -> str:
    """The analysis' main function: every entry point of the folder, both kinds of caller."""
    robot = p = layout["robot"]
    lines = [f'#include "{robot}.h"', '#include "__fc_builtin.h"', "",
             f"typedef {p}_real real;", f"#define N {p.upper()}_N", "",
             "static void box(real *x, int count, double half) {",
             "  int i;",
             "  for (i = 0; i < count; ++i) x[i] = (real)Frama_C_double_interval(-half, half);",
             "}", "",
             "static void any(void *x, unsigned long size) { Frama_C_make_unknown(x, size); }", ""]
    calls = []
    for name, spec in _kernels(layout).items():
        args = ", ".join(spec["inputs"])
        decl = " ".join(f"real {a}[N]; box({a}, N, {BOX[a]!r});" for a in spec["inputs"])
        lines += [f"static void eva_{name}(void) {{", f"  {decl}",
                  f"  real out[{spec['out']}];", "  int i;", f"  {p}_{name}({args}, out);",
                  f"  for (i = 0; i < {spec['out']}; ++i) Frama_C_show_each_kernel"
                  f"(\"{name}\", out[i]);", "}", ""]
        calls.append(f"eva_{name}")
    if "structs" in layout:
        codes = sorted(layout["laws"].values())
        codes_e = sorted(layout["estimators"].values())  # what gains.estimator may hold
        lines += [
            f"static const int codes[{len(codes)}] = {{{', '.join(map(str, codes))}}};", "",
            "static void reference(" + p + "_reference *ref) {",
            f"  box(ref->q, N, {BOX['ref.q']!r}); box(ref->qd, N, {BOX['ref.qd']!r});",
            f"  box(ref->qdd, N, {BOX['ref.qdd']!r}); box(ref->qddd, N, {BOX['ref.qddd']!r});",
            "}", "",
            "static void eva_initialised(void) {",
            f"  {p}_gains g;", f"  {p}_state s;", f"  {p}_reference ref;",
            "  real q0[N], q[N], qd[N], tau[N];", "  int i, status;",
            f"  {p}_default_gains(&g);",
            f"  g.law = codes[Frama_C_interval(0, {len(codes) - 1})];",
            f"  g.estimator = Frama_C_interval({min(codes_e)}, {max(codes_e)});",
            f"  box(q0, N, {BOX['q']!r});",
            f"  if ({p}_init(&s, &g, q0) < 0) return;",
            f"  box(q, N, {BOX['q']!r}); box(qd, N, {BOX['qd']!r}); reference(&ref);",
            f"  status = {p}_step(&s, q, Frama_C_nondet(0, 1) ? qd : 0, &ref, tau);",
            "  Frama_C_show_each_status_step(status);",
            "  for (i = 0; i < N; ++i) Frama_C_show_each_tau(i, tau[i], s.gains.tau_max[i]);",
            f"  status = {p}_set_gains(&s, &g);",
            "  Frama_C_show_each_status_set_gains(status);",
            f"  status = {p}_reset(&s, q);",
            "  Frama_C_show_each_status_reset(status);",
            "}", "",
            # Any gains init accepts (each arbitrary bytes): the torque bound must hold for
            # what set_gains lets in, not only for the defaults.
            "static void eva_any_gains(void) {",
            f"  {p}_gains g;", f"  {p}_state s;", f"  {p}_reference ref;",
            "  real q0[N], q[N], qd[N], tau[N];", "  int i, status;",
            "  any(&g, sizeof g);",
            f"  box(q0, N, {BOX['q']!r});",
            f"  if ({p}_init(&s, &g, q0) < 0) return;",
            f"  box(q, N, {BOX['q']!r}); box(qd, N, {BOX['qd']!r}); reference(&ref);",
            f"  status = {p}_step(&s, q, Frama_C_nondet(0, 1) ? qd : 0, &ref, tau);",
            "  Frama_C_show_each_status_any_gains_step(status);",
            "  for (i = 0; i < N; ++i) Frama_C_show_each_tau_any_gains(i, tau[i]);",
            "}", "",
            "static void eva_any_bits(void) {",
            f"  {p}_gains g;", f"  {p}_state s;", f"  {p}_reference ref;",
            "  real q[N], qd[N], tau[N];", "  int status;",
            "  any(&s, sizeof s); any(&g, sizeof g); any(&ref, sizeof ref);",
            "  any(q, sizeof q); any(qd, sizeof qd);",
            f"  status = {p}_step(&s, q, Frama_C_nondet(0, 1) ? qd : 0, &ref, tau);",
            "  Frama_C_show_each_status_any_step(status);",
            f"  status = {p}_set_gains(&s, &g);",
            "  Frama_C_show_each_status_any_set_gains(status);",
            f"  status = {p}_reset(&s, q);",
            "  Frama_C_show_each_status_any_reset(status);",
            f"  status = {p}_init(&s, &g, q);",
            "  Frama_C_show_each_status_any_init(status);",
            "}", ""]
        calls += ["eva_initialised", "eva_any_gains", "eva_any_bits"]
    lines += ["void eva_main(void) {", *(f"  {c}();" for c in calls), "}", ""]
    return "\n".join(lines)


def analyse(folder: Path, work: Path, precision: str = "double",
            timeout: float = 600, data_model: str = "lp64",
            options: tuple[str, ...] = OPTIONS) -> EvaReport:
    """Run Eva on every source of `folder` from the harness, in one of MACHDEPS' data models;
    alarms from the CSV report."""
    layout_path = next(folder.glob("*_layout.json"))
    layout = json.loads(layout_path.read_text())
    robot = layout["robot"]
    work.mkdir(parents=True, exist_ok=True)
    main = work / f"eva_{robot}_{precision}.c"
    main.write_text(harness(layout))
    report = work / f"eva_{robot}_{precision}_{data_model}.csv"
    defines = ["-DSMC_USE_FLOAT"] if precision == "float" else []
    cmd = ["frama-c", *options, "-machdep", MACHDEPS[data_model], "-main", "eva_main",
           "-cpp-extra-args=" + " ".join([f"-I{folder}", *defines]),
           str(main), *sorted(str(c) for c in folder.glob(f"{robot}_*.c")),
           "-then", "-report-csv", str(report)]
    start = time.perf_counter()
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)
    seconds = time.perf_counter() - start
    if run.returncode != 0 or not report.exists():
        raise RuntimeError(f"frama-c failed ({run.returncode}) on {folder}:\n"
                           f"{run.stdout[-3000:]}\n{run.stderr[-3000:]}")
    (work / f"eva_{robot}_{precision}_{data_model}.log").write_text(run.stdout)
    shown: dict[str, list[str]] = {}
    for message in _messages(run.stdout):
        m = _SHOW.search(message)
        if m:
            shown.setdefault(m.group(1), []).append(m.group(2))
    analysed = next((ln.strip() for ln in run.stdout.splitlines()
                     if "functions analyzed" in ln), "")
    return EvaReport(robot, precision, list(_kernels(layout)) +
                     (["init", "reset", "set_gains", "step"] if "structs" in layout else []),
                     _alarms(report), shown, analysed, seconds)


def _messages(log: str) -> list[str]:
    """Frama-C's messages, each on one line: it wraps a long one onto indented lines and
    appends the call stack (-eva-print-callstacks), which is cut off here."""
    out: list[str] = []
    for line in log.splitlines():
        if line.startswith("[") or not out:
            out.append(line.strip())
        else:
            out[-1] += " " + line.strip()
    return [m.split(" stack: ", 1)[0] for m in out]


def _alarms(report: Path) -> list[Alarm]:
    """Every property Eva could not prove valid (the harness states no assertion of its own,
    so each is a run-time-error alarm Eva generated)."""
    out = []
    with report.open(newline="") as f:
        for row in csv.DictReader(f, delimiter="\t"):
            if row.get("status", "").strip().lower() in ("valid", "valid under hyp.",
                                                         "considered valid"):
                continue
            if row.get("property kind", "") in ("assigns clause", "from clause"):
                continue  # of specified library functions (copysign, the harness' builtins)
            out.append(Alarm(Path(row.get("file", "")).name, int(row.get("line") or 0),
                             row.get("function", ""), row.get("property kind", ""),
                             row.get("status", ""), row.get("property", "")))
    return out
