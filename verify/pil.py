"""Processor-in-the-loop: the generated controller runs as firmware under QEMU
(runtime_c/targets/pil_target.c), the plant on the host, one sample per period over two FIFOs
(semihosting file I/O blocks the emulator until the host answers, so they run in lockstep).
Beside the target, the host build of the same precision steps on the same samples: the torques
are compared with the metric and tolerances of the open-loop replay (tests/test_targets.py),
and the target's instructions per period are counted from QEMU's execution log."""

from __future__ import annotations

import contextlib
import errno
import os
import select
import subprocess
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from smcgen.bindings.runtime import Controller, load, read_layout
from smcgen.derive.errors import ModelError

from smcgen.paths import default_generated

from . import targets
from .checks import FLOAT_TOL, STEP_TOL

ANSWER_TIMEOUT = 60.0  # s per answer, QEMU's start included (a traced step takes ~0.1 s)


class TargetController:
    """A controller whose `init` and `step` run on the target (simulate's ControllerLike)."""

    def __init__(self, model, target: str, precision: str, work: Path, law: str,
                 generated: Path | None = None, count: bool = False,
                 timeout: float = ANSWER_TIMEOUT) -> None:
        generated = generated or default_generated(model.name)
        self._spec = targets.TARGETS[target]
        work.mkdir(parents=True, exist_ok=True)
        self.n = model.n
        self._fifos = (work / "pil_in.fifo", work / "pil_out.fifo")
        for f in self._fifos:
            if f.exists():
                f.unlink()
            os.mkfifo(f)
        flags, objs = targets.target_objects(model.name, target, precision,
                                             work / f"pil_{target}_{precision}", generated)
        layout = read_layout(generated, model.name)
        self.elf = targets._link(
            model.name, target, flags, objs, generated, work / "none.h", "pil_target.c",
            work / f"pil_{target}_{precision}.elf",
            (f'-DPIL_IN="{self._fifos[0]}"', f'-DPIL_OUT="{self._fifos[1]}"',
             f"-DPIL_LAW={layout['laws'][law]}"))
        self._log = work / "pil.trace" if count else None
        trace = (*targets.TRACE, "-D", str(self._log)) if count else ()
        self._qemu = subprocess.Popen(
            [*self._spec.qemu, *trace, "-kernel", str(self.elf)],
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, stdin=subprocess.DEVNULL)
        self._target = target
        self._timeout = timeout
        self._buffer = b""
        # Neither FIFO may block on a target that never opens it: the answers' end is opened
        # without waiting for its writer, the questions' end polls for its reader.
        self._out = os.open(self._fifos[1], os.O_RDONLY | os.O_NONBLOCK)
        self._in = self._open_questions(time.monotonic() + timeout)

    def _failed(self, what: str) -> ModelError:
        """What to say when the target is gone or silent (QEMU killed, hung, or the firmware
        stopped): QEMU's exit code and the end of its messages, never a bare broken pipe."""
        code = self._qemu.poll()
        if code is None:
            self._qemu.kill()
            self._qemu.wait()
        err = (self._qemu.stderr.read() or b"").decode(errors="replace").strip()
        state = (f"QEMU exited with code {code}" if code is not None
                 else "QEMU was stopped")
        tail = f": {err.splitlines()[-1]}" if err else ""
        return ModelError(self._target, "(pil)", f"{what} ({state}{tail})")

    def _open_questions(self, deadline: float) -> int:
        while True:
            try:
                fd = os.open(self._fifos[0], os.O_WRONLY | os.O_NONBLOCK)
            except OSError as exc:  # ENXIO: the target has not opened it yet
                if exc.errno != errno.ENXIO:
                    raise
            else:
                os.set_blocking(fd, True)
                return fd
            if self._qemu.poll() is not None:
                raise self._failed("the target ended before it opened its input")
            if time.monotonic() > deadline:
                raise self._failed(f"the target did not open its input within "
                                   f"{self._timeout:g} s")
            time.sleep(0.01)

    def _readline(self) -> str:
        deadline = time.monotonic() + self._timeout
        while b"\n" not in self._buffer:
            left = deadline - time.monotonic()
            if left <= 0:
                raise self._failed(f"the target did not answer within {self._timeout:g} s")
            ready, _, _ = select.select([self._out], [], [], min(left, 0.5))
            chunk = os.read(self._out, 65536) if ready else b""
            if chunk:
                self._buffer += chunk
            elif self._qemu.poll() is not None:  # end of file, and no writer will come
                raise self._failed("the target stopped answering")
            elif ready:
                time.sleep(0.005)  # end of file before the target opened its output
        line, _, self._buffer = self._buffer.partition(b"\n")
        return line.decode()

    def _ask(self, line: str) -> list[float]:
        try:
            os.write(self._in, (line + "\n").encode())
        except BrokenPipeError:
            raise self._failed("the target stopped reading") from None
        return [float(x) for x in self._readline().split()]

    @staticmethod
    def _text(values) -> str:
        return " ".join(repr(float(x)) for x in values)

    def init(self, q0: np.ndarray) -> int:
        return int(self._ask("i " + self._text(q0))[0])

    def step(self, q: np.ndarray, ref: tuple[np.ndarray, ...],
             qd: np.ndarray | None = None) -> tuple[int, np.ndarray]:
        if qd is not None:
            raise ValueError("the PIL firmware estimates the velocity (qd must be None)")
        got = self._ask("s " + " ".join(self._text(x) for x in (q, *ref)))
        return int(got[0]), np.array(got[1:1 + self.n])

    def close(self) -> list[int]:
        """End the firmware; the instructions of each step (empty unless counting)."""
        with contextlib.suppress(BrokenPipeError):  # gone already: reported where it failed
            os.write(self._in, b"x\n")
        os.close(self._in)
        os.close(self._out)
        try:
            self._qemu.wait(timeout=self._timeout)
        except subprocess.TimeoutExpired:
            self._qemu.kill()
            self._qemu.wait()
        for f in self._fifos:
            f.unlink()
        if self._log is None:
            return []
        counts = targets.marked_counts(self.elf, self._log, f"{self._spec.tools}nm")
        return [c - counts[0] for c in counts[1:]]


@dataclass
class PilResult:
    target: str
    precision: str
    steps: int
    max_rel_error: float  # target against the host build, the replay's metric
    tolerance: float
    statuses: dict[int, int]
    instructions: list[int] = field(default_factory=list)
    rms_error_deg: float = 0.0  # tracking error of the closed loop the target ran

    @property
    def passed(self) -> bool:
        return self.max_rel_error <= self.tolerance


def run(model, target: str, precision: str, work: Path, law: str | None = None,
        duration: float | None = None, count: bool = False,
        generated: Path | None = None) -> PilResult:
    """The scenario's closed loop with the target in it and the host build shadowing it."""
    from smcgen.simulate.loop import simulate
    from smcgen.simulate.world import scenario_world

    law = law or model.controller.laws[0]
    world, exercise = scenario_world(model, 1)
    target_ctrl = TargetController(model, target, precision, work, law, generated, count)
    host = Controller(load(model, precision, generated=generated), law=law)
    host_tau: list[np.ndarray] = []
    target_tau: list[np.ndarray] = []
    statuses: dict[int, int] = {}

    class Shadowed:
        def init(self, q0: np.ndarray) -> int:
            host.init(q0)
            return target_ctrl.init(q0)

        def step(self, q, ref, qd=None):
            status, tau = target_ctrl.step(q, ref)
            host_tau.append(host.step(q, ref)[1])
            target_tau.append(tau)
            statuses[status] = statuses.get(status, 0) + 1
            return status, tau

    try:
        result = simulate(model, world, exercise, Shadowed(), f"pil {target}",
                          duration=duration)
    finally:
        counts = target_ctrl.close()
    tol = STEP_TOL if precision == "double" else FLOAT_TOL
    error = targets.relative_error(np.array(target_tau), np.array(host_tau))
    return PilResult(target, precision, len(target_tau), error, tol, statuses, counts,
                     result.metrics()["rms_error_deg"])
