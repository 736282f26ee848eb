"""The numeric environment that makes an optimiser's or a fit's output the same on every CPU.

`excite` runs SLSQP over singular values, and `record`, `identify` and `identify-loop` evaluate
sines, cosines and powers millions of times; their last bits depend on which code the libraries
pick for the CPU they find, and an optimiser turns a last bit into another trajectory (condition
numbers 263.8 / 255.4 / 249.5 for one seed under OpenBLAS's default, Prescott and one-thread
kernels on one AMD EPYC). Identification then moved a link mass by 70 % between machines.

Generation needs none of this (docs/design.md, "Deterministic output": it prints nothing that
BLAS, LAPACK or libm computed). These commands instead run in a child process whose libraries
are told to take one path on every x86-64 CPU:

- OpenBLAS (numpy's and scipy's): the Prescott kernels (SSE3, run by every x86-64 CPU) on one
  thread, so no blocking or reduction order follows the cache sizes or the core count; MKL,
  where a numpy is built on it, in its conditional-reproducibility mode on one thread;
- numpy: every runtime-dispatched SIMD level off, so its loops are the baseline build's;
- glibc's libm: its AVX, AVX2, FMA and FMA4 variants masked (GLIBC_TUNABLES), so `sin`,
  `exp`, `pow` round as on a CPU without them (on an AMD EPYC the two differ in the last bit
  for about one argument in 1,500: sin 0.078 %, cos 0.066 %, exp 0.066 %, pow 0.068 %, drawn
  uniformly in [-10, 10]).

The same versions of Python, numpy, scipy, CasADi and glibc are still assumed: pinning removes
the CPU from the result, not the software.
"""

from __future__ import annotations

import os
import pickle
import platform
import subprocess
import sys
from collections.abc import Callable, Mapping, Sequence
from typing import Any, TypeVar

T = TypeVar("T")

MARKER = "SMCGEN_PINNED_NUMERICS"  # set in the child: never pin twice (the tests set it to
# show what the libraries do unpinned)
_X86 = platform.machine().lower() in ("x86_64", "amd64")
_LIBM_MASK = "glibc.cpu.hwcaps=-AVX,-AVX2,-FMA,-FMA4,-AVX512F"


def _numpy_dispatch() -> str:
    """numpy's runtime-dispatched SIMD features (all of them are disabled)."""
    try:
        from numpy._core._multiarray_umath import __cpu_dispatch__  # numpy >= 2
    except ImportError:  # pragma: no cover - numpy 1.x
        from numpy.core._multiarray_umath import __cpu_dispatch__
    return " ".join(__cpu_dispatch__)


def environment(base: Mapping[str, str]) -> dict[str, str]:
    """`base` with the pinned settings (module docstring) in place of the user's."""
    env = {k: v for k, v in base.items() if k not in ("NPY_ENABLE_CPU_FEATURES",)}
    env.update({"OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                "MKL_CBWR": "COMPATIBLE", "NPY_DISABLE_CPU_FEATURES": _numpy_dispatch(),
                MARKER: "1"})
    if _X86:
        env["OPENBLAS_CORETYPE"] = "Prescott"
        if sys.platform.startswith("linux"):
            others = [t for t in base.get("GLIBC_TUNABLES", "").split(":")
                      if t and not t.startswith("glibc.cpu.hwcaps=")]
            env["GLIBC_TUNABLES"] = ":".join([*others, _LIBM_MASK])
    else:
        env.pop("OPENBLAS_CORETYPE", None)
    return env


def is_pinned(env: Mapping[str, str]) -> bool:
    return env.get(MARKER) == "1"


def run_pinned(argv: Sequence[str]) -> int:
    """`smcgen ARGV` again in a pinned child, sharing this process's standard streams; its exit
    code (130 for an interrupt, as the command itself returns)."""
    cmd = [sys.executable, "-m", "smcgen.cli", *argv]
    with subprocess.Popen(cmd, env=environment(os.environ)) as child:
        try:
            return child.wait()
        except KeyboardInterrupt:  # the child has the same SIGINT: let it finish its cleanup
            child.wait()
            return 130


def call(fn: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """fn(*args, **kwargs) in a pinned child (here, if this process is pinned): what the API
    writes is then what the command writes. `fn` and its arguments travel by pickle to a child
    of this interpreter, and its result or exception comes back the same way."""
    if is_pinned(os.environ):
        return fn(*args, **kwargs)
    proc = subprocess.run([sys.executable, "-m", "smcgen.pinned"],
                          input=pickle.dumps((fn, args, kwargs)), stdout=subprocess.PIPE,
                          env=environment(os.environ), check=False)
    if proc.returncode != 0 or not proc.stdout:
        raise RuntimeError(f"the pinned child for {fn.__qualname__} ended with exit code "
                           f"{proc.returncode}")
    ok, value = pickle.loads(proc.stdout)
    if not ok:
        raise value
    return value


def _child() -> None:
    """The other end of `call`: the result on the original standard output, which everything
    the function prints (Python or C) is kept off."""
    channel = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    fn, args, kwargs = pickle.loads(sys.stdin.buffer.read())
    try:
        result: tuple[bool, Any] = (True, fn(*args, **kwargs))
    except Exception as exc:  # every error goes back to the caller
        result = (False, exc)
    try:
        data = pickle.dumps(result)
    except Exception as exc:  # an unpicklable result or error
        data = pickle.dumps((False, RuntimeError(f"{type(exc).__name__}: {exc}")))
    channel.write(data)
    channel.flush()


if __name__ == "__main__":
    _child()
