"""`smcgen bench`: speed and size of the generated controller, side by side in one run.

Timings are medians over interleaved rounds in one pinned process (runtime_c/bench), printed as
ratios; nothing here is asserted. The Python reference is timed in this process right after.
"""

from __future__ import annotations

import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
from smcgen.bindings.runtime import check_generated, read_layout
from smcgen.bindings.toolchain import (
    CORTEX_M,
    PEER_C,
    PINOCCHIO_DEFINES,
    cmeel_prefix,
    compile_objects,
    robot_defines,
    size_of,
)
from smcgen.codegen.generate import generate
from smcgen.derive.model import with_law_set
from smcgen.derive.robot import RobotModel
from smcgen.laws import paper_pair
from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_model
from smcgen.oracle.reference import Gains, ReferenceController

from smcgen.paths import default_generated, models_dir, runtime_dir

from . import host_counts, peers
from .cpu import host_cpu
from .peers import Peers
from .targets import CLOCKS_MHZ, kernel_instructions, step_instructions
from .targets import available as cortexm_available


def _write_pinocchio_model(model: RobotModel, path: Path) -> None:
    pm = from_model(model)
    rows = [" ".join(repr(float(g)) for g in model.gravity)]
    for i in range(1, pm.njoints):
        pl, inertia = pm.jointPlacements[i], pm.inertias[i]
        vals = [*pl.rotation.ravel(), *pl.translation, inertia.mass, *inertia.lever,
                *inertia.inertia.ravel(), pm.armature[i - 1]]
        rows.append(" ".join(repr(float(v)) for v in vals))
    path.write_text("\n".join(rows) + "\n")


VARIANTS = {"O2": ("-O2",), "O2_x86-64-v3": ("-O2", "-march=x86-64-v3"), "O3": ("-O3",)}


# The harness's translation units (runtime_c/bench), the longest compile first so that the
# cores finish together: the route families (minutes of Pinocchio's templates each), then the
# timing loop, which includes no Pinocchio header.
HARNESS_UNITS = ("routes_dual", "routes_fixed", "routes_library", "bench_main")


class _Compiles:
    """The harness's compiles, run in the background at most `os.cpu_count()` at a time (each
    unit at each level: Pinocchio's templates take minutes, the cores build them side by
    side); `wait` raises on the first that failed, `kill` ends those still running."""

    def __init__(self, commands: list[tuple[list[str], Path]]) -> None:
        self._live: list[subprocess.Popen] = []
        self._lock = threading.Lock()
        self._killed = False
        self._pool = ThreadPoolExecutor(max_workers=os.cpu_count() or 2)
        self._futures = [self._pool.submit(self._run, cmd, obj) for cmd, obj in commands]

    def _run(self, cmd: list[str], obj: Path) -> None:
        with open(obj.with_suffix(".err"), "w") as err:  # a pipe unread for minutes could fill
            with self._lock:
                if self._killed:
                    return
                job = subprocess.Popen(cmd, stderr=err)
                self._live.append(job)
            job.wait()
        if job.returncode != 0 and not self._killed:
            raise subprocess.CalledProcessError(job.returncode, cmd,
                                                stderr=obj.with_suffix(".err").read_text())

    def wait(self) -> None:
        try:
            for future in self._futures:
                future.result()
        except BaseException:
            self.kill()
            raise
        self._pool.shutdown()

    def kill(self) -> None:
        with self._lock:
            self._killed = True
            for job in self._live:
                job.kill()
        self._pool.shutdown(cancel_futures=True)


def _start_harness(model: RobotModel, work: Path, generated: Path,
                   levels: tuple[str, ...] = ("-O2", "-O3"),
                   peers: Peers | None = None) -> tuple[_Compiles, dict[str, list[Path]]]:
    """The harness's compiles at `levels`, started in the background; `_link_bench` ends them."""
    prefix = cmeel_prefix()
    inc = [f"-I{runtime_dir() / 'include'}", f"-I{generated}",
           f"-I{prefix / 'include'}", "-I/usr/include/eigen3"]
    with_peers = (peers.defines() + peers.include_dirs()) if peers else []
    # Each unit at the same level as the generated C: -O2, and -O3 for both sides; template
    # instantiation links against libpinocchio_default.
    objects: dict[str, list[Path]] = {level: [] for level in levels}
    commands = []
    for unit in HARNESS_UNITS:
        for level in levels:
            obj = work / f"{unit}{level}.o"
            objects[level].append(obj)
            commands.append((["g++", level, "-std=c++17", "-DNDEBUG", *PINOCCHIO_DEFINES,
                              "-DPINOCCHIO_ENABLE_TEMPLATE_INSTANTIATION",
                              *robot_defines(model.name),
                              *(with_peers if unit == "bench_main" else []), *inc, "-c",
                              str(runtime_dir() / "bench" / f"{unit}.cpp"), "-o", str(obj)],
                             obj))
    return _Compiles(commands), objects


def _link_bench(model: RobotModel, work: Path, generated: Path,
                started: tuple[_Compiles, dict[str, list[Path]]],
                peers: Peers | None = None) -> dict[str, Path]:
    """Wait for the harness's compiles, then build and link one binary per variant."""
    compiles, harness = started
    prefix = cmeel_prefix()
    compiles.wait()
    exes = {}
    for name, flags in VARIANTS.items():
        if flags[0] not in harness:
            continue
        objs = compile_objects(model.name, work / name, flags=flags, generated=generated)
        # each peer's generated C by the same compiler at the same flags
        for p in peers.built if peers else ():
            objs.append(work / name / f"{p.name}.o")
            subprocess.run(["gcc", *PEER_C, *flags, "-c", str(p.source), "-o", str(objs[-1])],
                           check=True, capture_output=True)
        exe = work / f"bench_{name}"
        subprocess.run(["g++", *map(str, harness[flags[0]]), *map(str, objs),
                        f"-L{prefix / 'lib'}", "-lpinocchio_default",
                        f"-Wl,-rpath,{prefix / 'lib'}", "-lm", "-o", str(exe)],
                       check=True, capture_output=True)
        exes[name] = exe
    return exes


def _build_bench(model: RobotModel, work: Path, generated: Path,
                 levels: tuple[str, ...] = ("-O2", "-O3"),
                 peers: Peers | None = None) -> dict[str, Path]:
    """The bench binaries, built now (`_start_harness`, then `_link_bench`)."""
    return _link_bench(model, work, generated,
                       _start_harness(model, work, generated, levels, peers), peers)


def _run_bench(exes: dict[str, Path], model_file: Path, rounds: int, batch: int,
               repeats: int) -> dict[str, dict[str, float]]:
    """Alternate the binaries `repeats` times; median of their medians per candidate."""
    samples: dict[str, dict[str, list[float]]] = {k: {} for k in exes}
    for _ in range(repeats):
        for name, exe in exes.items():
            out = subprocess.run([str(exe), str(model_file), str(rounds), str(batch)],
                                 check=True, capture_output=True, text=True).stdout
            for line in out.splitlines():
                key, value = line.split()  # one "name figure" per line
                samples[name].setdefault(key, []).append(float(value))
    # a tail figure is the worst over the repeats; every other the median of their medians
    return {name: {k: float(np.max(v) if k.endswith(("_p999", "_max")) else np.median(v))
                   for k, v in per.items()} for name, per in samples.items()}


def _python_step_ns(model: RobotModel, count: int) -> float:
    pd = PinocchioDynamics(from_model(model))
    ctrl = ReferenceController(model, pd, Gains.from_model(model, estimator="backward"))
    q0 = 0.5 * (model.q_min + model.q_max)
    ctrl.init(q0)
    z = np.zeros(model.n)
    times = []
    for k in range(count):
        q = q0 + 0.005 * np.sin(0.1 * k + np.arange(model.n))
        t0 = time.perf_counter_ns()
        ctrl.step(q, (q0, z, z, z))
        times.append(time.perf_counter_ns() - t0)
    return float(np.median(times))


def _generate_seconds(model: RobotModel, work: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "smcgen.cli", "generate", model.path, "--out",
                    str(work / "gen")], check=True, capture_output=True)
    return time.perf_counter() - t0


def _compile_seconds(model: RobotModel, work: Path,
                     generated: Path) -> tuple[float, dict[str, int]]:
    """Serial -O2 compile of the whole folder, and -fstack-usage per function."""
    t0 = time.perf_counter()
    compile_objects(model.name, work / "stack", flags=("-O2", "-fstack-usage"),
                    generated=generated)
    seconds = time.perf_counter() - t0
    stack: dict[str, int] = {}
    for su in (work / "stack").glob("*.su"):
        for line in su.read_text().splitlines():
            loc, size, _ = line.rsplit(None, 2)
            stack[loc.rsplit(":", 1)[-1]] = int(size)
    return seconds, stack


def _profile_sizes(model: RobotModel, work: Path, all_compile_s: float, all_bytes: int,
                   all_c_bytes: int) -> dict[str, dict[str, float]]:
    """Bytes and serial -O2 compile time of each kernel profile (`generate --kernels`)."""
    from smcgen.fileio.folder import write

    out = {"all": {"bytes": all_bytes, "c_bytes": all_c_bytes, "compile_s": all_compile_s}}
    gen = generate(model, kernels="controller")
    folder = work / "profile_controller"
    write(gen.files, folder, model.name)
    t0 = time.perf_counter()
    compile_objects(model.name, work / "profile_objects", flags=("-O2",), generated=folder)
    out["controller"] = {"bytes": gen.total_bytes, "c_bytes": c_source_bytes(gen),
                         "compile_s": time.perf_counter() - t0}
    return out


def _law_set_sizes(model: RobotModel) -> dict[str, int]:
    """C bytes of `generate --kernels controller` for each law alone, the paper's two and the
    model's whole set: what a firmware with that set links."""
    assert model.controller is not None
    held = model.controller.laws
    sets = [(law,) for law in held]
    if set(paper_pair()) <= set(held):
        sets.append(paper_pair())
    sets.append(held)
    out = {}
    for laws in dict.fromkeys(sets):
        gen = generate(with_law_set(model, laws), kernels="controller")
        out[", ".join(laws)] = c_source_bytes(gen)
    return out


def c_source_bytes(gen) -> int:
    """What a C build reads of a generated folder: its .c and .h files."""
    return sum(len(t.encode()) for f, t in gen.files.items() if f.endswith((".c", ".h")))


def _sim_speeds(model: RobotModel, generated: Path, quick: bool) -> dict[str, Any]:
    """Simulated seconds per wall second of one closed-loop run on one core: the Python loop
    (Pinocchio plant) over 2 s, and the native loop (the generated plant in C) over the whole
    exercise at the scenario's RK4 substeps and, unless quick, at fewer, with the integration
    error per sample each leaves against td/80 (from the same states and torques)."""
    import dataclasses

    from smcgen.simulate.c_plant import CLoop
    from smcgen.simulate.loop import make_controller, simulate
    from smcgen.simulate.world import scenario_world

    world, exercise = scenario_world(model)
    t0 = time.perf_counter()
    ctrl = make_controller(model, "nsotsmc", "c", generated)
    simulate(model, world, exercise, ctrl, "nsotsmc", duration=2.0)
    python = 2.0 / (time.perf_counter() - t0)
    loop = CLoop(model, generated)
    td = model.controller.sample_time
    out: dict[str, Any] = {"python_loop": python, "exercise_s": exercise.duration,
                           "scenario_substeps": world.substeps, "native_loop": {}}
    reference = loop.run(world, exercise, "nsotsmc")
    for sub in sorted({world.substeps, 1} | (set() if quick else {2, 5}), reverse=True):
        w = dataclasses.replace(world, substeps=sub)
        best = math.inf
        for _ in range(1 if quick else 3):
            t0 = time.perf_counter()
            loop.run(w, exercise, "nsotsmc")
            best = min(best, time.perf_counter() - t0)
        fine = dataclasses.replace(world, substeps=80)
        err = 0.0
        for k in range(0, reference.t.size - 1, max(1, reference.t.size // 25)):
            state = (reference.q[k], reference.v[k], reference.tau[k], k * td)
            q_f, _ = loop.advance(fine, *state[:3], state[3], td / 80)
            q_s, _ = loop.advance(w, *state[:3], state[3], td / sub)
            err = max(err, float(np.abs(q_s - q_f).max()))
        out["native_loop"][sub] = {"x_real_time": exercise.duration / best,
                                   "per_sample_error_rad": err}
    return out


def cortex_m_instructions(model: RobotModel, work: Path,
                          generated: Path | None = None) -> dict[str, float]:
    """Executed instructions per step: the M7 double build and the M4F float build."""
    if not cortexm_available():
        return {}
    return {f"{t} {p}": step_instructions(model, t, p, work / "count", generated)
            for t, p in (("cortex-m7", "double"), ("cortex-m4f", "float"))}


def cortex_m_sizes(model: RobotModel, work: Path,
                   generated: Path | None = None) -> dict[str, dict[str, int]]:
    if shutil.which("arm-none-eabi-gcc") is None:
        return {}
    return {target: size_of(compile_objects(model.name, work / target, cc="arm-none-eabi-gcc",
                                            flags=("-O2", *flags), generated=generated))
            for target, flags in CORTEX_M.items()}


# M0 + df/dt with Pinocchio, the candidates for its strongest route (runtime_c/bench): crba and
# computeABADerivatives (today's route); crba, the tree Cholesky, nonLinearEffects and
# computeRNEADerivatives at a = f, through the wheel's compiled code or instantiated here.
STRONG_ROUTES = {"pinocchio_crba_abaderiv": "crba + computeABADerivatives",
                 "pinocchio_strong_dyn": "crba + cholesky + nonLinearEffects + "
                                         "computeRNEADerivatives (wheel's compiled code)",
                 "pinocchio_strong_dyn_fixed": "the same, fixed-size, instantiated at -O2",
                 "pinocchio_dual_dyn": "crba + cholesky + nonLinearEffects, then df/dt from one "
                                       "RNEA pass on dual numbers along (qd, qdd)"}
# The law around the routes above that have a step of their own: the faster counts.
STRONG_STEPS = ("pinocchio_strong_step", "pinocchio_dual_step")


def run_bench(model: RobotModel, quick: bool = False,
              generated: Path | None = None) -> dict[str, Any]:
    generated = (generated or default_generated(model.name)).resolve()
    check_generated(model, generated)
    present = read_layout(generated, model.name)["kernels"]
    rounds, batch, repeats = (30, 200, 1) if quick else (500, 200, 3)
    gen = generate(model)
    with tempfile.TemporaryDirectory(prefix="smcgen-bench-") as tmp:
        work = Path(tmp)
        model_file = work / "model.txt"
        _write_pinocchio_model(model, model_file)
        built = peers.build(model, model_file, work, cppadcg=not quick)
        # the -O3 harness takes minutes to compile (Pinocchio's templates): not in --quick
        started = _start_harness(model, work, generated,
                                 ("-O2",) if quick else ("-O2", "-O3"), built)
        try:  # meanwhile the counts, which no load changes; every time is taken after
            target_counts = _target_counts(model, work, generated, built)
            sizes = cortex_m_sizes(model, work, generated)
            instructions = cortex_m_instructions(model, work, generated)
        except BaseException:
            started[0].kill()
            raise
        exes = _link_bench(model, work, generated, started, built)
        timings = _run_bench(exes, model_file, rounds, batch, repeats)
        counts = _host_counts(model, work, exes, model_file, built)
        py_ns = _python_step_ns(model, 300 if quick else 3000)
        gen_s = _generate_seconds(model, work)
        compile_s, stack = _compile_seconds(model, work, generated)
        profiles = _profile_sizes(model, work, compile_s, gen.total_bytes, c_source_bytes(gen))
    step_flops = gen.flops("ctrl_dyn")
    o2 = timings["O2"]
    cpu = host_cpu()
    limit_ns = cpu.fp_limit_ns(step_flops)
    step_stack = stack.get(f"{model.name}_step", 0) + max(
        stack.get(f"{model.name}_ctrl_dyn", 0), stack.get("solve_spd", 0))
    result = {
        "model": model.name,
        "machine": f"{platform.processor() or platform.machine()}, {cpu.model}, {cpu.isa}",
        "cpu": {"model": cpu.model, "vendor": cpu.vendor, "isa": cpu.isa,
                "measured_ghz": cpu.ghz, "scalar_fp_per_cycle": cpu.scalar_fp_per_cycle,
                "ports": cpu.ports},
        "ctrl_dyn_fp_limit": None if limit_ns is None else {
            "limit_ns": limit_ns, "ratio": o2["smcgen_ctrl_dyn"] / limit_ns,
            "flops_per_cycle": step_flops / (o2["smcgen_ctrl_dyn"] * cpu.ghz)},
        "quick": quick,
        "step_ns": {"smcgen_c": o2["smcgen_step"], "smcgen_c_x86_64_v3":
                    timings["O2_x86-64-v3"]["smcgen_step"], "pinocchio_cpp": o2["pinocchio_step"],
                    "pinocchio_strong": min(o2[k] for k in STRONG_STEPS),
                    "python_reference": py_ns},
        "dynamics_ns": {"smcgen_ctrl_dyn": o2["smcgen_ctrl_dyn"],
                        "pinocchio_crba_abaderiv": o2["pinocchio_crba_abaderiv"],
                        "pinocchio_strong": min(o2[k] for k in STRONG_ROUTES),
                        **{k: o2[k] for k in STRONG_ROUTES}},
        "strongest_route": min(STRONG_ROUTES, key=lambda k: o2[k]),
        "strong_route_agreement": {"dfdt": o2["strong_route_dfdt_diff"],
                                   "M0": o2["strong_route_M_diff"]},
        "kernel_ns": {k.removeprefix("smcgen_"): v for k, v in o2.items() if k.startswith(
            "smcgen_") and not k.startswith(("smcgen_step", "smcgen_law_"))},
        "step_distribution_ns": {"p50": o2["smcgen_step_p50"], "p99.9": o2["smcgen_step_p999"],
                                 "max": o2["smcgen_step_max"],
                                 "clock_overhead": o2["clock_overhead"]},
        "step_saturated_share": o2["saturated_share"],
        "law_step_ns": {law: o2[f"smcgen_law_{law}"] for law in model.controller.laws},
        "law_set_bytes": _law_set_sizes(model),
        "ratio_pinocchio_over_smcgen": o2["pinocchio_step"] / o2["smcgen_step"],
        "ratio_pinocchio_strong_over_smcgen": {
            "step": min(o2[k] for k in STRONG_STEPS) / o2["smcgen_step"],
            "dynamics": min(o2[k] for k in STRONG_ROUTES) / o2["smcgen_ctrl_dyn"]},
        "ratio_python_over_smcgen": py_ns / o2["smcgen_step"],
        "O3": {"smcgen_step": timings["O3"]["smcgen_step"],
               "smcgen_ctrl_dyn": timings["O3"]["smcgen_ctrl_dyn"],
               "pinocchio_step": timings["O3"]["pinocchio_step"],
               "pinocchio_strong_step": min(timings["O3"][k] for k in STRONG_STEPS),
               "pinocchio_strong_dyn": min(timings["O3"][k] for k in STRONG_ROUTES)}
        if "O3" in timings else None,
        "generate_s": gen_s,
        "compile_s": compile_s,
        "generated_c_bytes": gen.total_bytes,
        "profiles": profiles,
        "step_flops": step_flops,
        "kernel_flops": {k.name: k.flops for k in gen.kernels},
        "max_stack_bytes": step_stack,
        "stack_bytes": dict(sorted(stack.items())),
        "cortex_m": sizes,
        "cortex_m_instructions_per_step": instructions,
        "simulation": _sim_speeds(model, generated, quick),
        "peers": _peer_figures(built, timings),
        "host_counts": counts,
        "target_counts": target_counts,
        "skipped": [*(f"kernel {k} alone: the folder holds no {k}" for k in
                      (k.name for k in gen.kernels) if k not in present),
                    *built.skipped,
                    *(() if counts else ("host counts: valgrind is not installed",))],
    }
    print(markdown(result))
    return result


def _peer_figures(built: Peers, timings: dict[str, dict[str, float]]) -> dict[str, Any]:
    """Each peer's time at each level beside ctrl_dyn's, and its agreement with ctrl_dyn."""
    o2 = timings["O2"]
    return {p.name: {"how": p.how,
                     "ns": {level: t[p.name] for level, t in timings.items()},
                     "over_smcgen": {level: t[p.name] / t["smcgen_ctrl_dyn"]
                                     for level, t in timings.items()},
                     "agreement": {"M0": o2[f"agreement_{p.name}_M0"],
                                   "dfdt": o2[f"agreement_{p.name}_dfdt"]}}
            for p in built.built}


# What the host counts cover: smcgen's ctrl_dyn and step, each peer, the library's routes.
COUNTED = ("smcgen_ctrl_dyn", "smcgen_step", *STRONG_ROUTES, *STRONG_STEPS)


def _host_counts(model: RobotModel, work: Path, exes: dict[str, Path], model_file: Path,
                 built: Peers) -> dict[str, Any]:
    """Exact per-call counts at -O2 and -O3 (callgrind) and ctrl_dyn's objects (objdump)."""
    if not host_counts.callgrind_available():
        return {}
    names = [*COUNTED, *(p.name for p in built.built)]
    calls = {level: host_counts.per_call(exes[level], model_file, names, work / f"cg_{level}")
             for level in ("O2", "O3") if level in exes}
    objects = {level: {"smcgen_ctrl_dyn": host_counts.object_ops(
                           work / level / f"{model.name}_ctrl_dyn.o"),
                       **{p.name: host_counts.object_ops(work / level / f"{p.name}.o")
                          for p in built.built}}
               for level in calls}
    return {"per_call": calls, "objects": objects}


# The targets with double-precision FP hardware, where the peers' double C is a fair match.
DOUBLE_TARGETS = ("cortex-m7", "rv64gc")


def _target_counts(model: RobotModel, work: Path, generated: Path,
                   built: Peers) -> dict[str, dict[str, float]]:
    """ctrl_dyn's and each peer's instructions per call under QEMU, in double."""
    # kernel_instructions keys a peer by its source's stem, which is the peer's name
    peers = tuple((p.source, p.macro) for p in built.built)
    return {target: kernel_instructions(model, target, work / "kernel_counts", generated, peers)
            for target in DOUBLE_TARGETS if cortexm_available(target)}


def _fp_limit_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    cpu, lim = r.get("cpu"), r.get("ctrl_dyn_fp_limit")
    if not cpu:
        return []
    clock = f"{cpu['measured_ghz']:.2f} GHz measured" if cpu["measured_ghz"] else "not measured"
    rows = [("CPU: ISA level, clock under load (dependent adds), scalar FP ops per cycle",
             f"{cpu['isa']}, {clock}, {cpu['scalar_fp_per_cycle'] or 'unknown'} "
             f"({cpu['ports']})")]
    if lim:
        rows.append(("ctrl_dyn against its FP-port limit (flops / ports / clock)",
                     f"{r['dynamics_ns']['smcgen_ctrl_dyn']:.0f} ns against "
                     f"{lim['limit_ns']:.0f} ns: {lim['ratio']:.2f}x the limit, "
                     f"{lim['flops_per_cycle']:.2f} flops per cycle"))
    return rows


def _peer_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for p in r.get("peers", {}).values():
        times = ", ".join(f"{p['ns'][lv]:.0f} ns at -{lv.replace('_', ' -march=')} "
                          f"({p['over_smcgen'][lv]:.2f}x ctrl_dyn's)" for lv in p["ns"])
        rows.append((f"M0 + df/dt: {p['how']}",
                     f"{times}; agrees with ctrl_dyn to {p['agreement']['M0']:.1e} (M0), "
                     f"{p['agreement']['dfdt']:.1e} (df/dt), relative"))
    return rows


def _target_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    rows = []
    for target, per in r.get("target_counts", {}).items():
        mine = per["smcgen_ctrl_dyn"]
        rows.append((f"{target} double, instructions per call under QEMU: ctrl_dyn; each peer "
                     "(its ratio to ctrl_dyn)", f"{mine:,.0f}; " + ", ".join(
                         f"{k} {v:,.0f} ({v / mine:.2f}x)" for k, v in per.items()
                         if k != "smcgen_ctrl_dyn")))
    return rows


def _count_rows(r: dict[str, Any]) -> list[tuple[str, str]]:
    counts = r.get("host_counts")
    if not counts:
        return []
    rows = []
    per_call, levels = counts["per_call"], list(counts["per_call"])
    for name in per_call[levels[0]]:
        figs = " / ".join(f"{per_call[lv][name]['Ir']:,.0f}" for lv in levels)
        data = per_call[levels[0]][name]
        rows.append((f"instructions per call (callgrind, {' / '.join('-' + lv for lv in levels)})"
                     f": {name}", f"{figs} (data reads + writes at -{levels[0]}: "
                     f"{data['Dr'] + data['Dw']:,.0f})"))
    for lv, objects in counts["objects"].items():
        for name, o in objects.items():
            rows.append((f"{name}'s object at -{lv}: instructions, flops (FMA as 2), memory "
                         "operands per flop (literals, stack)",
                         f"{o['instructions']:,}, {o['flops']:,}, "
                         f"{o['memory_operand'] / max(o['flops'], 1):.2f} "
                         f"({o['constant_operand'] / max(o['flops'], 1):.2f}, "
                         f"{o['stack_operand'] / max(o['flops'], 1):.2f})"))
    return rows


def markdown(r: dict[str, Any]) -> str:
    s, d, o3 = r["step_ns"], r["dynamics_ns"], r["O3"]
    kernels = ", ".join(f"{k} {v:.0f}" for k, v in r["kernel_ns"].items())
    rows = [
        ("controller step, generated C, -O2", f"{s['smcgen_c']:.0f} ns"),
        ("controller step, generated C, -O2 -march=x86-64-v3", f"{s['smcgen_c_x86_64_v3']:.0f} ns"),
        ("same law by hand with Pinocchio C++ (crba + computeABADerivatives)",
         f"{s['pinocchio_cpp']:.0f} ns"),
        ("same law, strongest Pinocchio route found (crba + cholesky + nonLinearEffects, df/dt "
         "by computeRNEADerivatives or a dual-number RNEA, the faster; sqrt as the generated "
         "step)",
         f"{s['pinocchio_strong']:.0f} ns"),
        ("same law, Python reference (numpy + Pinocchio bindings)",
         f"{s['python_reference'] / 1000:.1f} us"),
        ("smcgen step, each call timed alone (clock's "
         f"{r['step_distribution_ns']['clock_overhead']:.0f} ns subtracted): p50 / p99.9 / max",
         " / ".join(f"{r['step_distribution_ns'][k]:.0f}" for k in ("p50", "p99.9", "max"))
         + " ns"),
        ("ratio Pinocchio C++ / smcgen", f"{r['ratio_pinocchio_over_smcgen']:.1f}x"),
        ("ratio strongest Pinocchio route / smcgen: step, M0 + df/dt",
         f"{r['ratio_pinocchio_strong_over_smcgen']['step']:.1f}x, "
         f"{r['ratio_pinocchio_strong_over_smcgen']['dynamics']:.1f}x"),
        ("ratio Python / smcgen", f"{r['ratio_python_over_smcgen']:.0f}x"),
        ("-O3 on both sides: step smcgen / strongest Pinocchio route (ratio); M0 + df/dt",
         f"{o3['smcgen_step']:.0f} / {o3['pinocchio_strong_step']:.0f} ns "
         f"({o3['pinocchio_strong_step'] / o3['smcgen_step']:.1f}x); "
         f"{o3['smcgen_ctrl_dyn']:.0f} / {o3['pinocchio_strong_dyn']:.0f} ns "
         f"({o3['pinocchio_strong_dyn'] / o3['smcgen_ctrl_dyn']:.1f}x)" if o3
         else "not measured with --quick"),
        ("M0 + df/dt: smcgen ctrl_dyn", f"{d['smcgen_ctrl_dyn']:.0f} ns"),
        *((f"M0 + df/dt: Pinocchio, {label}", f"{d[key]:.0f} ns")
          for key, label in STRONG_ROUTES.items()),
        ("M0 + df/dt: the fastest Pinocchio route in this run",
         STRONG_ROUTES[r["strongest_route"]]),
        ("strongest route vs ctrl_dyn, largest difference (df/dt, M0)",
         f"{r['strong_route_agreement']['dfdt']:.1e}, {r['strong_route_agreement']['M0']:.1e}"),
        *_peer_rows(r),
        *_count_rows(r),
        *_target_rows(r),
        ("kernels alone (ns)", kernels),
        ("step of each law, from its state after init (ns)",
         ", ".join(f"{k} {v:.0f}" for k, v in r["law_step_ns"].items())),
        ("generate --kernels controller, C bytes per law set",
         "; ".join(f"[{k}] {v / 1024:.1f} KiB" for k, v in r["law_set_bytes"].items())),
        ("flops of M0 + df/dt (counted from the algorithm)", str(r["step_flops"])),
        *_fp_limit_rows(r),
        ("generation (fresh process, derive + emit)", f"{r['generate_s']:.2f} s"),
        (f"compile of generated/{r['model']} at -O2 (serial)", f"{r['compile_s']:.2f} s"),
        ("generated C", f"{r['generated_c_bytes'] / 1024:.1f} KiB"),
        ("stack of step (+ deepest callee)", f"{r['max_stack_bytes']} B"),
        *((f"generate --kernels {name}: C sources + headers (whole folder), serial -O2 compile",
           f"{p['c_bytes'] / 1024:.1f} KiB ({p['bytes'] / 1024:.1f} KiB), {p['compile_s']:.2f} s")
          for name, p in r["profiles"].items()),
    ]
    sim = r["simulation"]
    rows.append(("closed loop, Python loop + Pinocchio plant (simulated s per s)",
                 f"{sim['python_loop']:.2f}x real time"))
    for sub, fig in sim["native_loop"].items():
        mark = " (the scenario's)" if sub == sim["scenario_substeps"] else ""
        rows.append((f"closed loop, native C loop, RK4 at td/{sub}{mark}, "
                     f"{sim['exercise_s']:.2f} s exercise",
                     f"{fig['x_real_time']:.1f}x real time "
                     f"({fig['x_real_time'] / sim['python_loop']:.0f}x the Python loop; "
                     f"per-sample error vs td/80 {fig['per_sample_error_rad']:.1e} rad)"))
    rows += [(f"{t} .text/.data/.bss", f"{z['text']}/{z['data']}/{z['bss']} B")
             for t, z in r["cortex_m"].items()]
    for label, count in r["cortex_m_instructions_per_step"].items():
        target = label.split()[0]
        mhz = CLOCKS_MHZ[target]
        rows.append((f"{label}: instructions per step under QEMU (share of 500 us at {mhz:g} MHz, "
                     "one instruction per cycle)",
                     f"{count:.0f} ({count / mhz:.1f} us, {count / (mhz * 500):.1%})"))
    head = f"Benchmark of {r['model']} on {r['machine']}" + (" (quick)" if r["quick"] else "")
    return "\n".join([head, "", "| what | figure |", "|---|---|",
                      *(f"| {a} | {b} |" for a, b in rows),
                      *(f"\nskipped: {line}" for line in r.get("skipped", ()))])


if __name__ == "__main__":  # pragma: no cover
    from smcgen.derive.model import load_model

    print(json.dumps(run_bench(load_model(models_dir() / "ets_marse.toml"), quick=True)))
