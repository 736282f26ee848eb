"""The controller's datasheet per embedded target, in the precision its FPU runs: flash, RAM,
worst-case stack of `step`, instructions per step typical, worst measured and bounded (each libm
entry at its function's measured worst, verify/libm_cost.py), and the static-analysis results,
each measured from the generated folder (nothing here is a constant)."""

from __future__ import annotations

import re
import subprocess
import tempfile
from dataclasses import asdict, dataclass, field
from pathlib import Path

from smcgen.bindings.runtime import read_layout

from smcgen.paths import default_generated

from . import eva, libm_cost, misra, targets

_PLAUSIBLE = ("angle 1e6", "angle 1e18", "angle 3e38")  # beyond 16 turns: libm's long path
# The sheet's instruction rows (instruction_figures' keys) and their labels.
INSTRUCTION_ROWS = {
    "typical": "instructions per step, tracking a moving reference (the first law)",
    "worst_within_16_turns": "instructions per step, worst measured (abs(q) <= 100 rad)",
    "bound_within_16_turns": "instructions per step, bound (abs(q) <= 100 rad; libm at its worst)",
    "worst_any_input": "instructions per step, worst measured (any finite input)",
    "bound_any_input": "instructions per step, bound (any finite input; libm at its worst)",
    "worst_refusal": "instructions of a refused sample, worst measured",
    "bound_refusal": "instructions of a refused sample, bound (libm at its worst)"}


@dataclass
class TargetSheet:
    target: str
    precision: str
    flash_text: int  # bytes of .text over the folder's objects
    flash_rodata: int
    ram_state: int  # sizeof(<robot>_state) on the target
    ram_gains: int
    step_stack: int  # bytes: step's frame plus its deepest call chain (libm excluded)
    step_stack_path: list[str]
    instructions: dict[str, int] = field(default_factory=dict)  # typical / worst figures
    # bytes the deepest of worst_test.c's calls used, painted under QEMU (libm included), and
    # that call's name; 0 when the instruction runs were skipped
    step_stack_painted: int = 0
    step_stack_painted_case: str = ""


@dataclass
class Datasheet:
    robot: str
    laws: list[str]
    targets: list[TargetSheet]
    eva: dict[str, object] = field(default_factory=dict)
    misra: dict[str, object] = field(default_factory=dict)
    float_vs_double: dict[str, float] = field(default_factory=dict)
    not_measured: list[str] = field(default_factory=list)  # what this machine lacked, and why

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> Datasheet:
        """The sheet `to_json` wrote (docs/data/datasheet-<robot>.json)."""
        return cls(**{**data, "targets": [TargetSheet(**t) for t in data["targets"]]})


def _sections(objs: list[Path], tools: str) -> dict[str, int]:
    out = subprocess.run([f"{tools}size", "-A", *map(str, objs)], check=True,
                         capture_output=True, text=True).stdout
    total: dict[str, int] = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) >= 2 and parts[0].startswith(".") and parts[1].isdigit():
            key = ".rodata" if parts[0].startswith(".rodata") else (
                ".text" if parts[0].startswith(".text") else parts[0])
            total[key] = total.get(key, 0) + int(parts[1])
    return total


def _struct_sizes(robot: str, tools: str, flags: list[str], folder: Path,
                  work: Path) -> dict[str, int]:
    """sizeof the state and the gains as the target's compiler lays them out."""
    src = work / "sizes.c"
    src.write_text(f'#include "{robot}.h"\nchar smc_size_state[sizeof({robot}_state)];\n'
                   f"char smc_size_gains[sizeof({robot}_gains)];\n")
    obj = work / "sizes.o"
    subprocess.run([f"{tools}gcc", *flags, f"-I{folder}", "-c", str(src), "-o", str(obj)],
                   check=True, capture_output=True)
    out = subprocess.run([f"{tools}nm", "-S", str(obj)], check=True, capture_output=True,
                         text=True).stdout
    sizes = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[3].startswith("smc_size_"):
            sizes[parts[3][len("smc_size_"):]] = int(parts[1], 16)
    return sizes


def call_graph_stack(entry: str, objs: list[Path]) -> tuple[int, list[str]]:
    """Worst stack of step over its call graph, from the .su and .ci files gcc wrote beside
    the objects (-fstack-usage, -fcallgraph-info)."""
    frames: dict[str, int] = {}
    edges: dict[str, set[str]] = {}
    for obj in objs:
        for line in obj.with_suffix(".su").read_text().splitlines():
            where, size, _kind = line.rsplit("\t", 2)
            frames[where.rsplit(":", 1)[-1]] = int(size)
        ci = obj.with_suffix(".ci").read_text()
        for a, b in re.findall(r'edge:\s*\{\s*sourcename:\s*"([^"]+)"\s*targetname:\s*"([^"]+)"',
                               ci):
            edges.setdefault(a.rsplit(":", 1)[-1], set()).add(b.rsplit(":", 1)[-1])

    def deepest(fn: str, seen: tuple[str, ...]) -> tuple[int, list[str]]:
        best: tuple[int, list[str]] = (0, [])
        for callee in sorted(edges.get(fn, ())):
            if callee in frames and callee not in seen:  # libm and other externals: not ours
                best = max(best, deepest(callee, (*seen, callee)), key=lambda t: t[0])
        return frames.get(fn, 0) + best[0], [fn, *best[1]]

    return deepest(entry, (entry,))


def float_vs_double(model, folder: Path, steps: int = 400) -> dict[str, float]:
    """The host's float and double builds along the same run (positions a millidegree-scale
    offset from the exercise): the largest torque difference, in N m and relative to the
    torque (the replay's metric)."""
    import numpy as np

    rows = targets.reference_run(model, steps)
    taus = {p: targets.host_torques(model, rows, p, folder) for p in ("double", "float")}
    return {"max_abs_nm": float(np.max(np.abs(taus["float"] - taus["double"]))),
            "max_rel": targets.relative_error(taus["float"], taus["double"]), "steps": steps}


def build(model, folder: Path | None = None, instructions: bool = True,
          analysis: bool = True, libm_rounds: int = 0) -> Datasheet:
    """The sheet of `folder`'s controller; libm_rounds: rounds of the search for libm's worst
    arguments on top of the systematic and kept ones (verify/libm_cost.py)."""
    folder = folder or default_generated(model.name)
    robot = model.name
    layout = read_layout(folder, robot)
    sheets = []
    missing: list[str] = []
    with tempfile.TemporaryDirectory(prefix="smcgen-datasheet-") as tmp:
        work = Path(tmp)
        for target, spec in targets.TARGETS.items():
            if not spec.available():  # said in the sheet, not dropped silently
                missing.append(f"{target} (no {spec.cc} or {spec.qemu[0]}: run ./setup.sh)")
                continue
            precision = spec.precision
            tools = spec.tools
            tw = work / target
            # One build: -fstack-usage and -fcallgraph-info write beside the objects and do
            # not change the code, so sizes and stack come from the same objects.
            flags, objs = targets.target_objects(robot, target, precision, tw, folder,
                                                 ("-fstack-usage", "-fcallgraph-info=su"))
            sections = _sections(objs, tools)
            sizes = _struct_sizes(robot, tools, flags, folder, tw)
            entry = f"{robot}_step{layout['symbol_suffix'][precision]}"
            stack, path = call_graph_stack(entry, objs)
            sheet = TargetSheet(target, precision, sections.get(".text", 0),
                                sections.get(".rodata", 0), sizes["state"], sizes["gains"],
                                stack, path)
            if instructions:
                cases = targets.worst_case(model, target, precision, tw / "worst", folder)
                libm = libm_cost.measured(target, precision, tw / "libm", libm_rounds)
                sheet.instructions = instruction_figures(cases, layout_first_law(layout),
                                                         model.controller.estimator, libm)
                sheet.step_stack_painted, sheet.step_stack_painted_case = \
                    targets.painted_stack(model, target, precision, tw / "worst", folder)
            sheets.append(sheet)
        sheet_eva: dict[str, object] = {}
        sheet_misra: dict[str, object] = {}
        if analysis and not eva.available():
            missing.append("Frama-C Eva (no frama-c: run ./setup.sh)")
        if analysis and not misra.available():
            missing.append("MISRA (no cppcheck: run ./setup.sh)")
        if analysis and eva.available():
            report = eva.analyse(folder, work / "eva")
            sheet_eva = {"alarms": len(report.alarms), "entry_points": report.entry_points,
                         "tau_bounds": [list(b) for b in report.tau_bounds()],
                         "coverage": report.analysed}
        if analysis and misra.available():
            found = misra.findings(folder, work / "misra")
            record = misra.record()
            sheet_misra = {"findings": dict(sorted(
                               misra.counts(found).items(),
                               key=lambda kv: [int(x) for x in kv[0].split(".")])),
                           "unrecorded": len(misra.unrecorded(found, record)),
                           "deviations": sorted(record)}
    return Datasheet(robot, list(layout.get("laws", {})), sheets, sheet_eva, sheet_misra,
                     float_vs_double(model, folder), missing)


def instruction_figures(cases: dict[str, targets.WorstCall], first_law: str, estimator: str,
                        libm: libm_cost.Costs | None = None) -> dict[str, int]:
    """The sheet's instruction rows from targets.worst_case's calls: typical is the first law
    tracking a moving reference with the model's estimator (velocity estimated); the worst rows
    are the maxima over every enumerated case; the bound rows (given libm's measured costs)
    the same maxima with every libm entry at its function's worst over the range."""
    steps = {k: c for k, c in cases.items() if not k.startswith("refuse:")}
    refusals = [c for k, c in cases.items() if k.startswith("refuse:")]
    plausible = [c for k, c in steps.items() if not any(a in k for a in _PLAUSIBLE)]
    typical = [c.instructions for k, c in steps.items()
               if k.startswith(f"{first_law}:{estimator},estimated,moving,error")]
    figures = {"typical": max(typical),
               "worst_within_16_turns": max(c.instructions for c in plausible),
               "worst_any_input": max(c.instructions for c in steps.values()),
               "worst_refusal": max(c.instructions for c in refusals),
               "cases": len(cases)}
    if libm is not None:
        within, anywhere = libm.maxima(within_limit=True), libm.maxima(within_limit=False)
        figures |= {
            "bound_within_16_turns": max(libm_cost.bound(c, within) for c in plausible),
            "bound_any_input": max(libm_cost.bound(c, anywhere) for c in steps.values()),
            "bound_refusal": max(libm_cost.bound(c, anywhere) for c in refusals)}
    return figures


def layout_first_law(layout: dict) -> str:
    laws = layout.get("laws", {})
    return min(laws, key=laws.get) if laws else ""


def _instruction_rows(sheet: Datasheet) -> list[tuple[str, list[str]]]:
    return [(label, [f"{t.instructions[key]:,}" for t in sheet.targets])
            for key, label in INSTRUCTION_ROWS.items()
            if all(key in t.instructions for t in sheet.targets)]


def _table(sheet: Datasheet, rows: list[tuple[str, list[str]]]) -> str:
    cols = [f"{t.target} ({t.precision})" for t in sheet.targets]
    lines = ["| | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    lines += [f"| {label} | " + " | ".join(vals) + " |" for label, vals in rows]
    return "\n".join(lines) + "\n"


def table(sheet: Datasheet) -> str:
    """The sheet's table: sizes, stack and instructions per target (markdown)."""
    rows = [("flash .text / .rodata, bytes", [f"{t.flash_text:,} / {t.flash_rodata:,}"
                                              for t in sheet.targets]),
            ("RAM: sizeof state / gains, bytes", [f"{t.ram_state:,} / {t.ram_gains:,}"
                                                  for t in sheet.targets]),
            ("stack of step, bytes (libm not included)", [f"{t.step_stack:,}"
                                                          for t in sheet.targets])]
    if all(t.step_stack_painted for t in sheet.targets):
        rows.append(("stack of step, bytes, painted (libm included)",
                     [f"{t.step_stack_painted:,}" for t in sheet.targets]))
    return _table(sheet, rows + _instruction_rows(sheet))


def instruction_table(sheet: Datasheet) -> str:
    """The sheet's instruction rows alone (markdown)."""
    return _table(sheet, _instruction_rows(sheet))


def markdown(sheet: Datasheet) -> str:
    lines = [f"# {sheet.robot}: controller datasheet ({', '.join(sheet.laws)})", "",
             table(sheet)]
    if sheet.targets:
        lines.append(f"Deepest call chain of step: "
                     f"{' -> '.join(sheet.targets[0].step_stack_path)}.")
        if sheet.targets[0].step_stack_painted:
            lines.append("Deepest painted stack: " + "; ".join(
                f"{t.target} {t.step_stack_painted_case}" for t in sheet.targets) + ".")
    if sheet.float_vs_double:
        fd = sheet.float_vs_double
        lines.append(f"Float against double (host builds, {fd['steps']} samples of the "
                     f"exercise): max |tau_f - tau_d| {fd['max_abs_nm']:.2e} N m, "
                     f"{fd['max_rel']:.2e} of the torque.")
    if sheet.eva:
        bounds = ", ".join(f"{b[1]:g}" for b in sheet.eva["tau_bounds"])
        lines.append(f"Frama-C Eva: {sheet.eva['alarms']} alarms over "
                     f"{len(sheet.eva['entry_points'])} entry points "
                     f"({sheet.eva['coverage']}); |tau_i| <= {bounds} after a step.")
    if sheet.misra:
        found = ", ".join(f"{r} x{c}" for r, c in sheet.misra["findings"].items())
        lines.append(f"MISRA C:2012 (cppcheck): {found}; {sheet.misra['unrecorded']} not in the "
                     "deviation record.")
    if sheet.not_measured:
        lines.append(f"Not measured on this machine: {'; '.join(sheet.not_measured)}.")
    return "\n".join(lines) + "\n"
