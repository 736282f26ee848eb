"""How the generated code scales with the number of joints: `smcgen scaling`.

For generic serial chains of n revolute joints (modified DH, every a and d non-zero, twists
alternating +-pi/2, centres of mass off every axis, masses shrinking down the chain: nothing
in the kinematics vanishes, unlike ETS-MARSE's), one row each: generation in a fresh process,
the serial -O2 compile of the whole folder and of the controller profile, their sizes, the
flops of M0 + df/dt, and M0 + df/dt timed beside Pinocchio's two routes in the bench harness
(runtime_c/bench), side by side in one process. Large chains take minutes (the compile grows
faster than the code); the test suite runs the smallest.
"""

from __future__ import annotations

import math
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from smcgen.bindings.toolchain import compile_objects
from smcgen.codegen.generate import generate
from smcgen.derive.model import load_model
from smcgen.derive.model_writer import ModelWriter
from smcgen.fileio.folder import write

from . import host_counts, peers
from .bench import (
    STRONG_ROUTES,
    STRONG_STEPS,
    _build_bench,
    _run_bench,
    _write_pinocchio_model,
    c_source_bytes,
)
from .cpu import host_cpu

DEFAULT_DOFS = (3, 5, 7, 9, 12)


def generic_chain_toml(n: int) -> str:
    """A model file of the generic n-joint chain (module docstring)."""
    doc = ModelWriter.new(["A generic serial chain for smcgen scaling: every DH length non-zero, "
                           "nothing vanishes."])
    doc.section("robot", {"name": f"chain{n}", "title": f"generic {n}-joint chain",
                          "dh_convention": "modified", "angle_unit": "rad", "length_unit": "m",
                          "gravity": [0, 0, -9.81], "gravity_source": "scaling test: z up"})
    generic = "generic"
    for i in range(n):
        doc.append("joints", {
            "name": f"j{i + 1}", "type": "revolute",
            "alpha": 0 if i == 0 else ("-pi/2" if i % 2 else "pi/2"),
            "a": 0.0 if i == 0 else 0.05, "d": 0.12, "theta_offset": 0,
            "position_limits": ["-170*pi/180", "170*pi/180"], "velocity_limit": 2.0,
            "torque_limit": round(200 * 0.85**i, 3)})
        doc.set_drive(i, 0.1, 0.1, 0.2, dict.fromkeys(
            ("geometry", "limits", "armature", "friction"), generic))
    for i in range(n):
        scale = 0.85**i
        doc.append("links", {"name": f"link{i + 1}"})
        doc.set_body(i, round(4.0 * scale, 4), [0.02, -0.015, 0.06],
                     [[round(0.03 * scale, 6), round(0.001 * scale, 6), 0],
                      [round(0.001 * scale, 6), round(0.028 * scale, 6), 0],
                      [0, 0, round(0.012 * scale, 6)]],
                     dict.fromkeys(("mass", "com", "inertia"), generic))
    doc.section("controller", {"sample_time": 5e-4, "phi": 15.7, "lambda": 42.2, "k": 15,
                               "beta": 1.5, "estimator": "lowpass", "lowpass_cutoff_hz": 20.0,
                               "lowpass_damping": 0.7071, "source": "paper Table 2"})
    return doc.text()


def measure(n: int, work: Path, rounds: int = 200, batch: int = 100,
            timing: bool = True, cppadcg: bool = True,
            tools: Path | None = None) -> dict[str, Any]:
    """One row of the table for the n-joint chain; without `timing`, no bench harness (it
    compiles Pinocchio's templates for the chain: about two minutes per chain here)."""
    work.mkdir(parents=True, exist_ok=True)
    path = work / f"chain{n}.toml"
    path.write_text(generic_chain_toml(n))
    model = load_model(path)
    folder = work / "generated"
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "smcgen", "generate", str(path), "--out", str(folder)],
                   check=True, capture_output=True)
    gen_s = time.perf_counter() - t0
    gen = generate(model)
    t0 = time.perf_counter()
    compile_objects(model.name, work / "objects", flags=("-O2",), generated=folder)
    compile_s = time.perf_counter() - t0
    ctrl = generate(model, kernels="controller")
    ctrl_folder = work / "controller"
    write(ctrl.files, ctrl_folder, model.name)
    t0 = time.perf_counter()
    compile_objects(model.name, work / "ctrl_objects", flags=("-O2",), generated=ctrl_folder)
    ctrl_compile_s = time.perf_counter() - t0
    row = {"dof": n, "generate_s": gen_s, "compile_all_s": compile_s,
           "compile_controller_s": ctrl_compile_s, "all_c_bytes": c_source_bytes(gen),
           "controller_c_bytes": c_source_bytes(ctrl), "flops_ctrl_dyn": gen.flops("ctrl_dyn")}
    if not timing:
        return row
    pin_file = work / "model.txt"
    _write_pinocchio_model(model, pin_file)
    (work / "bench").mkdir()
    built = peers.build(model, pin_file, work / "bench", cppadcg, tools)
    exes = _build_bench(model, work / "bench", folder, ("-O2",), built)
    timings = _run_bench(exes, pin_file, rounds, batch, 1)["O2"]
    strong = min(timings[k] for k in STRONG_ROUTES if k != "pinocchio_crba_abaderiv")
    counted = ["smcgen_ctrl_dyn", *STRONG_ROUTES, *(p.name for p in built.built)]
    counts = ({k: c["Ir"] for k, c in host_counts.per_call(
        exes["O2"], pin_file, counted, work / "counts").items()}
        if host_counts.callgrind_available() else {})
    return {
        **row,
        "instructions": counts,
        "peers_ns": {p.name: timings[p.name] for p in built.built},
        "peers_agreement": max((timings[f"agreement_{p.name}_{part}"] for p in built.built
                                for part in ("M0", "dfdt")), default=0.0),
        "peers_skipped": list(built.skipped),
        "ctrl_dyn_ns": timings["smcgen_ctrl_dyn"],
        **({"ctrl_dyn_instructions": counts["smcgen_ctrl_dyn"]} if counts else {}),
        "pinocchio_crba_abaderiv_ns": timings["pinocchio_crba_abaderiv"],
        "pinocchio_strong_ns": strong,
        "step_ns": timings["smcgen_step"],
        "pinocchio_strong_step_ns": min(timings[k] for k in STRONG_STEPS),
        "fastest_route": STRONG_ROUTES[min(STRONG_ROUTES, key=lambda k: timings[k])],
        "agreement_dfdt": timings["strong_route_dfdt_diff"],
    }


def run_scaling(dofs: tuple[int, ...] = DEFAULT_DOFS, quick: bool = False,
                timing: bool = True) -> list[dict]:
    rows = []
    with tempfile.TemporaryDirectory(prefix="smcgen-scaling-") as tmp:
        for n in dofs:
            rows.append(measure(n, Path(tmp) / f"chain{n}", *((30, 100) if quick else (200, 100)),
                                timing=timing, cppadcg=not quick, tools=Path(tmp) / "tools"))
            print(f"chain{n}: done", file=sys.stderr, flush=True)
    print(markdown(rows))
    return rows


def _count_lines(rows: list[dict]) -> list[str]:
    """Instructions per call (callgrind) and the peers' times, where the rows have them."""
    counted = [r for r in rows if r.get("instructions")]
    if not counted:
        return []
    names = sorted({k for r in counted for k in r["peers_ns"]})
    lines = ["", "Instructions per call (callgrind, exact), and the peers that generate code "
             "(time, its ratio to ctrl_dyn's)", "",
             "| DOF | ctrl_dyn | fewest Pinocchio route (ratio) | "
             + " | ".join(names) + " |", "|" + "---|" * (3 + len(names))]
    for r in counted:
        ins = r["instructions"]
        fewest = min(ins[k] for k in STRONG_ROUTES)
        peer_cells = " | ".join(
            f"{ins[k]:,.0f}; {r['peers_ns'][k]:.0f} ns ({r['peers_ns'][k] / r['ctrl_dyn_ns']:.2f}x)"
            if k in r["peers_ns"] else "not built" for k in names)
        lines.append(f"| {r['dof']} | {ins['smcgen_ctrl_dyn']:,.0f} | {fewest:,.0f} "
                     f"({fewest / ins['smcgen_ctrl_dyn']:.1f}x) | {peer_cells} |")
    lines += [f"\nskipped: {s}" for s in sorted({s for r in counted for s in r["peers_skipped"]})]
    return lines


def markdown(rows: list[dict]) -> str:
    cpu = host_cpu(measure=False)
    head = (f"Scaling on {cpu.model}, {cpu.isa}: generic chains, -O2; M0 + df/dt timed beside "
            "Pinocchio in one process")
    lines = [head, "", "| DOF | generate | compile all / controller | C all / controller | "
             "flops M0 + df/dt | ctrl_dyn | Pinocchio crba + ABA deriv. | Pinocchio strongest | "
             "ratio (strongest) | step / strongest step |", "|" + "---|" * 10]
    for r in rows:
        timed = ("| not timed " * 5 + "|") if "ctrl_dyn_ns" not in r else (
            f"| {r['ctrl_dyn_ns']:.0f} ns | {r['pinocchio_crba_abaderiv_ns']:.0f} ns | "
            f"{r['pinocchio_strong_ns']:.0f} ns | "
            f"{r['pinocchio_strong_ns'] / r['ctrl_dyn_ns']:.1f}x | "
            f"{r['step_ns']:.0f} / {r['pinocchio_strong_step_ns']:.0f} ns |")
        lines.append(
            f"| {r['dof']} | {r['generate_s']:.2f} s | {r['compile_all_s']:.1f} / "
            f"{r['compile_controller_s']:.1f} s | {r['all_c_bytes'] / 1024:.0f} / "
            f"{r['controller_c_bytes'] / 1024:.0f} KiB | {r['flops_ctrl_dyn']} " + timed)
    lines += _count_lines(rows)
    if len(rows) > 1:  # growth exponents between the first and last row
        a, b = rows[0], rows[-1]
        k = math.log(b["dof"] / a["dof"])
        keys = [("flops", "flops_ctrl_dyn"), ("C size", "all_c_bytes"),
                ("compile", "compile_all_s"), ("ctrl_dyn time", "ctrl_dyn_ns"),
                ("ctrl_dyn instructions", "ctrl_dyn_instructions")]
        lines.append("")
        lines.append("growth ~ DOF^p between the ends: " + ", ".join(
            f"{label} p = {math.log(b[key] / a[key]) / k:.1f}" for label, key in keys
            if key in a and key in b))
    return "\n".join(lines)
