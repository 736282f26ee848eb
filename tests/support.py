"""Cached per-model objects the tests share: models, derivations, Pinocchio twins."""

from __future__ import annotations

import json
import subprocess
import sys
from functools import cache
from pathlib import Path

from smcgen.derive.dynamics import Dynamics
from smcgen.derive.model import load_model
from smcgen.derive.robot import RobotModel
from smcgen.oracle.pinocchio_model import PinocchioDynamics, from_model

ROOT = Path(__file__).resolve().parent.parent
MODELS = sorted((ROOT / "models").glob("*.toml"))
FIGURES: list[str] = []  # lines for the end-of-run summary (see conftest.py)


def smcgen(*args: str, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    """The command as a user runs it: a process of its own, output captured."""
    return subprocess.run([sys.executable, "-m", "smcgen", *args], capture_output=True, text=True,
                          cwd=cwd)


def controller_toml(sample_time: str = "5e-4", estimator: str = "backward") -> str:
    """The [controller] section of the test robots' model files: Table 2's gains."""
    return f"""[controller]
sample_time = {sample_time}
phi = 15.7
lambda = 42.2
k = 15
beta = 1.5
estimator = "{estimator}"
lowpass_cutoff_hz = 20
lowpass_damping = 0.7
source = "test"
"""


@cache
def model(name: str) -> RobotModel:
    return load_model(ROOT / "models" / f"{name}.toml")


@cache
def dynamics(name: str) -> Dynamics:
    return Dynamics(model(name))


@cache
def functions(name: str) -> dict:
    return dynamics(name).functions()


@cache
def pinocchio(name: str) -> PinocchioDynamics:
    return PinocchioDynamics(from_model(model(name)))


def with_laws(name: str, laws: tuple[str, ...], folder: Path) -> RobotModel:
    """A copy of models/<name>.toml in `folder` whose controller holds `laws` (the gains of the
    laws it drops removed): a firmware's choice of law set."""
    import tomlkit

    doc = tomlkit.parse((ROOT / "models" / f"{name}.toml").read_text())
    c = doc["controller"]
    c["laws"] = list(laws)
    from smcgen.laws import registry

    for law in registry().values():
        if law.name in laws:
            continue
        if law.table and law.table in c:
            del c[law.table]
        kept = {g.name for other in laws for g in registry()[other].gains}
        for g in law.gains:
            if law.table is None and g.name in c and g.name not in kept:
                del c[g.name]
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(tomlkit.dumps(doc))
    return load_model(path)


def out_of_range(gain) -> list[float]:
    """Values a law gain must refuse (smcgen.contract.Gain): NaN, infinities and the nearest
    numbers outside its range at each finite end."""
    import math

    bad = [math.nan, math.inf, -math.inf]
    bad.append(gain.low if not gain.low_closed else gain.low - max(1.0, abs(gain.low)))
    if math.isfinite(gain.high):
        bad.append(gain.high if not gain.high_closed else gain.high + max(1.0, abs(gain.high)))
    return bad


def quoted_datasheet(target: str) -> dict[str, int]:
    """The figures the docs show for `target`, from the JSON that README's and
    docs/firmware.md's tables are rendered from (verify/doc_tables.py, whose test holds the
    pages to it): each number of the target's sheet by its field name, the instruction counts
    by their keys."""
    from smcgen.verify import doc_tables

    sheet = json.loads(doc_tables.data_file("datasheet", "ets_marse").read_text())
    t = next(t for t in sheet["targets"] if t["target"] == target)
    return {**{k: v for k, v in t.items() if isinstance(v, int)}, **t["instructions"]}


def cross_gcc_is_the_docs(cc: str) -> bool:
    """Whether `cc` is the gcc major version README's datasheet names: its byte and
    instruction counts are that compiler's (and its newlib's or picolibc's)."""
    import re
    import subprocess

    text = (ROOT / "README.md").read_text()
    named = re.search(r"on its targets \(gcc (\d+)", text)
    got = subprocess.run([cc, "-dumpversion"], capture_output=True, text=True).stdout.strip()
    return named is not None and got.split(".")[0] == named.group(1)
