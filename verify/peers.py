"""The tools that generate code, built as peers of smcgen's ctrl_dyn (M0, then df/dt).

A user who wants generated dynamics code would try these before smcgen, so `smcgen bench` times
and counts them beside it, each at its strongest, compiled by the same compiler at the same
flags and linked into the same harness (runtime_c/bench/bench_main.cpp), which checks that each
agrees with smcgen on the bench's states:

- CasADi's own C generator (`casadi.Function.generate`) on the very SX graph smcgen prints, as
  it is and after CasADi's common-subexpression elimination: what smcgen's printer adds;
- Pinocchio's own code generation through CppADCodeGen (runtime_c/bench/cppadcg_ctrl_dyn.cpp):
  a tape of crba and aba, generated as its zero- and first-order sweeps.

A peer that cannot be built here (the cmeel-cppadcodegen wheel missing, a compiler error) is
skipped with the reason, which bench reports.
"""

from __future__ import annotations

import subprocess
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
from smcgen.bindings.toolchain import PINOCCHIO_DEFINES, cmeel_prefix
from smcgen.derive.dynamics import Dynamics
from smcgen.derive.robot import RobotModel

from smcgen.paths import runtime_dir


@dataclass(frozen=True)
class Peer:
    name: str  # its candidate in the harness: timings and counts are keyed by it
    source: Path  # its generated C
    define: str  # the macro that adds it to the harness
    how: str  # one line for the report
    macro: str  # how runtime_c/targets/kernel_count.c calls it: PEER_CASADI or PEER_CPPADCG


@dataclass(frozen=True)
class Peers:
    built: tuple[Peer, ...]
    skipped: tuple[str, ...]  # a peer that could not be built, and why

    def defines(self) -> list[str]:
        return [f"-D{p.define}" for p in self.built]

    def include_dirs(self) -> list[str]:
        return sorted({f"-I{p.source.parent}" for p in self.built})


def casadi_peers(model: RobotModel, work: Path) -> list[Peer]:
    """ctrl_dyn's SX graph through CasADi's generator, with and without its CSE."""
    fn = Dynamics(model).function("ctrl_dyn")
    inputs = fn.sx_in()
    out = []
    for name, define, cse in (("casadi_ctrl_dyn", "SMC_PEER_CASADI", False),
                              ("casadi_cse_ctrl_dyn", "SMC_PEER_CASADI_CSE", True)):
        peer = ca.Function(name, inputs, fn.call(inputs), {"cse": cse})
        folder = work / "peers"
        folder.mkdir(parents=True, exist_ok=True)
        # with_header: the harness includes its declaration; casadi_real stays double (the
        # float build is smcgen's own: CasADi's still calls double libm, printer.py says why).
        gen = ca.CodeGenerator(f"{name}.c", {"with_header": True})
        gen.add(peer)
        gen.generate(f"{folder}/")
        out.append(Peer(name, folder / f"{name}.c", define,
                        "CasADi's generator on smcgen's SX graph" + (", after CasADi's CSE"
                                                                       if cse else ""),
                        "PEER_CASADI"))
    return out


def cppadcg_generator(tools: Path) -> Path | str:
    """The CppADCodeGen generator (any robot: it reads the model file), or why it cannot be
    built. Built once into `tools`: Pinocchio's templates on the CG scalar take minutes."""
    prefix = cmeel_prefix()
    if not (prefix / "include" / "cppad" / "cg.hpp").exists():
        return ("Pinocchio + CppADCodeGen: the cmeel-cppadcodegen wheel is not installed "
                "(pip install cmeel-cppadcodegen)")
    generator = tools / "cppadcg_ctrl_dyn"
    if generator.exists():
        return generator
    tools.mkdir(parents=True, exist_ok=True)
    source = runtime_dir() / "bench" / "cppadcg_ctrl_dyn.cpp"
    # -O1: the generator runs once for milliseconds, and -O2 only lengthens its compile.
    build = subprocess.run(["g++", "-O1", "-std=c++17", "-DNDEBUG", *PINOCCHIO_DEFINES,
                            f"-I{prefix / 'include'}", "-I/usr/include/eigen3", str(source),
                            "-o", str(generator), f"-L{prefix / 'lib'}", "-lpinocchio_default",
                            f"-Wl,-rpath,{prefix / 'lib'}"], capture_output=True, text=True)
    if build.returncode != 0:
        first = next((line for line in build.stderr.splitlines() if "error" in line),
                     build.stderr.strip()[-300:])
        return f"Pinocchio + CppADCodeGen: the generator does not compile: {first}"
    return generator


def cppadcg_peer(model: RobotModel, model_file: Path, work: Path,
                 tools: Path | None = None) -> Peer | str:
    """Pinocchio + CppADCodeGen's ctrl_dyn, or why it could not be built."""
    folder = work / "peers"
    folder.mkdir(parents=True, exist_ok=True)
    generator = cppadcg_generator(tools or folder)
    if isinstance(generator, str):
        return generator
    c_file = folder / "cppadcg_ctrl_dyn.c"
    run = subprocess.run([str(generator), str(model_file), str(model.n), str(c_file)],
                         capture_output=True, text=True)
    if run.returncode != 0:
        return f"Pinocchio + CppADCodeGen: the generator failed: {run.stderr.strip()[-300:]}"
    return Peer("cppadcg_ctrl_dyn", c_file, "SMC_PEER_CPPADCG",
                "Pinocchio's crba and aba taped by CppAD, generated by CppADCodeGen (zero- and "
                "first-order sweeps)", "PEER_CPPADCG")


def build(model: RobotModel, model_file: Path, work: Path, cppadcg: bool = True,
          tools: Path | None = None) -> Peers:
    """Every peer this machine can build, and the reason for each it cannot; `tools` keeps the
    CppADCodeGen generator for the next robot (`smcgen scaling`)."""
    built: list[Peer] = list(casadi_peers(model, work))
    skipped = []
    cg = (cppadcg_peer(model, model_file, work, tools) if cppadcg else
          "Pinocchio + CppADCodeGen: not with --quick (its generator takes minutes to compile)")
    if isinstance(cg, str):
        skipped.append(cg)
    else:
        built.append(cg)
    return Peers(tuple(built), tuple(skipped))
