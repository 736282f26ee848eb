"""A careless or hostile user: gains anywhere in their legal range, model text that reaches C,
an output folder of their own, and input that must end in one line and exit 2.

The C side of the same classes (uninitialised state, gains written into the state, the
refused-sample timeout, every legal beta at rest, -Ofast) is runtime_c/tests/test_api.c and
test_law_helpers.c, run by tests/test_runtime_c.py.
"""

from __future__ import annotations

import dataclasses
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from smcgen.codegen.generate import generate
from smcgen.derive.errors import ModelError
from smcgen.derive.model import MAX_JOINTS, load_model
from smcgen.fileio import atomic
from smcgen.fileio import folder as output
from smcgen.verify import checks

from .support import FIGURES, ROOT, controller_toml, model, pinocchio

ETS = ROOT / "models" / "ets_marse.toml"
BASE = ETS.read_text()
CLI = [sys.executable, "-m", "smcgen.cli"]


def _run(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=300, cwd=cwd)


def _one_line_exit_2(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


def _model_file(tmp_path: Path, text: str, name: str = "robot.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


# ---- 1. every legal beta, in closed loop, joints at rest -------------------------------------

@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random_legal_beta_in_closed_loop_never_refuses(seed: int) -> None:
    """Random beta per joint in (1, 2), low-pass estimator, five joints at rest (their mu2
    decays towards 0 and subnormal): no refused sample, and the C matches the reference."""
    m = model("ets_marse")
    rng = np.random.default_rng(seed)
    beta = rng.uniform(1.0 + 1e-6, 2.0 - 1e-6, m.n)
    beta[seed % m.n] = (1.2, 1.9, 1.0001)[seed]  # the values that froze the robot before
    result = checks.check_closed_loop(m, pinocchio("ets_marse"), "nsotsmc", 1.5, False,
                                      estimator="lowpass", values={"beta": beta})
    for c in result:
        FIGURES.append(f"random beta (seed {seed}): {c.name}: {c.max_rel_err:.2e} ({c.detail})")
    assert all(c.passed for c in result), result


# ---- 6-8. files the user owns ---------------------------------------------------------------

def test_generate_leaves_the_users_files_alone(tmp_path: Path) -> None:
    out = tmp_path / "fw"
    (out / "src").mkdir(parents=True)
    (out / "main.c").write_text("int main(void) { return 0; }\n")
    (out / "src" / "notes.txt").write_text("mine\n")
    assert _run("generate", str(ETS), "--out", str(out)).returncode == 0
    assert (out / "main.c").read_text().startswith("int main")
    assert (out / "src" / "notes.txt").read_text() == "mine\n"
    assert (out / "ets_marse.h").is_file() and (out / output.MANIFEST).is_file()
    # A second run replaces its own files and still leaves the user's alone.
    assert _run("generate", str(ETS), "--out", str(out)).returncode == 0
    assert (out / "main.c").is_file() and (out / "src" / "notes.txt").is_file()


def test_generate_refuses_to_overwrite_a_file_it_did_not_write(tmp_path: Path) -> None:
    out = tmp_path / "fw"
    out.mkdir()
    (out / "README.md").write_text("# my firmware\n")
    line = _one_line_exit_2(_run("generate", str(ETS), "--out", str(out)))
    assert "README.md" in line and "not written by smcgen" in line
    assert (out / "README.md").read_text() == "# my firmware\n"
    assert sorted(p.name for p in out.iterdir()) == ["README.md"]  # nothing written


@pytest.mark.parametrize("target", ["file", "other robot"])
def test_generate_refuses_a_file_or_another_robots_folder(tmp_path: Path, target: str) -> None:
    out = tmp_path / "out"
    if target == "file":
        out.write_text("keep\n")
    else:
        assert _run("generate", str(ROOT / "models" / "puma560.toml"), "--out",
                    str(out)).returncode == 0
    before = {p.name: p.read_bytes() for p in out.iterdir()} if out.is_dir() else None
    _one_line_exit_2(_run("generate", str(ETS), "--out", str(out)))
    if target == "file":
        assert out.read_text() == "keep\n"
    else:
        assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.mark.parametrize("out", [".", ".."])
def test_out_dot_and_dotdot_write_only_their_own_files(tmp_path: Path, out: str) -> None:
    cwd = tmp_path / "a" / "b"
    cwd.mkdir(parents=True)
    target = cwd if out == "." else cwd.parent
    (target / "README.md").write_text("# mine\n")
    _one_line_exit_2(_run("generate", str(ETS), "--out", out, cwd=cwd))  # README.md is theirs
    assert (target / "README.md").read_text() == "# mine\n"
    (target / "README.md").unlink()
    assert _run("generate", str(ETS), "--out", out, cwd=cwd).returncode == 0
    assert (target / "ets_marse.h").is_file()


def test_files_no_longer_generated_are_removed_but_only_those(tmp_path: Path) -> None:
    gen = generate(model("ets_marse")).files
    out = tmp_path / "g"
    before = {**gen, "ets_marse_old_kernel.c": "/* Generated by smcgen */\n"}
    before[output.MANIFEST] = output.manifest_text(before, "ets_marse")  # an older generation
    output.write(before, out, "ets_marse")
    (out / "mine.c").write_text("int x;\n")
    output.write(gen, out, "ets_marse")
    assert not (out / "ets_marse_old_kernel.c").exists()
    assert (out / "mine.c").exists()


def test_a_write_killed_midway_leaves_a_folder_the_next_run_repairs(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    gen = generate(model("ets_marse")).files
    out = tmp_path / "g"
    output.write(gen, out, "ets_marse")
    changed = {name: text + "\n" for name, text in gen.items()}
    calls = {"n": 0}
    real_replace = os.replace

    def dying_replace(src, dst):
        calls["n"] += 1
        if calls["n"] == 5:
            raise KeyboardInterrupt  # killed between two renames
        real_replace(src, dst)

    monkeypatch.setattr(atomic.os, "replace", dying_replace)
    with pytest.raises(KeyboardInterrupt):
        output.write(changed, out, "ets_marse")
    monkeypatch.undo()
    assert out.is_dir() and all((out / n).is_file() for n in gen)  # every file old or new
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    assert output.stale_diff(gen, out)  # the mix is reported
    output.write(gen, out, "ets_marse")
    assert output.stale_diff(gen, out) == ""


@pytest.mark.parametrize("stray", ["empty file", "folder", "non-utf8 file"])
def test_check_reports_stray_entries(tmp_path: Path, stray: str) -> None:
    out = tmp_path / "g"
    assert _run("generate", str(ETS), "--out", str(out)).returncode == 0
    if stray == "empty file":
        (out / "ets_marse_extra.c").write_text("")
    elif stray == "folder":
        (out / "sub").mkdir()
    else:
        (out / "ets_marse_G0.c").write_bytes(b"\xff\xfe garbage\n")
    proc = _run("generate", str(ETS), "--out", str(out), "--check")
    assert proc.returncode == 1 and "Traceback" not in proc.stderr, proc.stderr
    assert "stale" in proc.stderr
    # the advice is the command that writes this folder, not ./generated's
    assert f"run 'smcgen generate {ETS} --out {out}'" in proc.stderr, proc.stderr


def test_check_advises_the_folder_and_kernels_it_checked(tmp_path: Path) -> None:
    out = tmp_path / "fw"
    assert _run("generate", str(ETS), "--out", str(out), "--kernels", "controller").returncode == 0
    (out / "README.md").write_text("edited\n")
    proc = _run("generate", str(ETS), "--out", str(out), "--kernels", "controller", "--check")
    assert proc.returncode == 1
    assert f"run 'smcgen generate {ETS} --out {out} --kernels controller'" in proc.stderr
    # the edited file would be refused by the command advised: check says which and why
    assert f"{out / 'README.md'} was edited by hand" in proc.stderr
    (out / "README.md").unlink()  # stale, nothing edited: the plain advice
    proc = _run("generate", str(ETS), "--out", str(out), "--kernels", "controller", "--check")
    assert proc.returncode == 1 and "edited by hand" not in proc.stderr
    assert _run("generate", str(ETS), "--out", str(out), "--kernels", "controller").returncode == 0


def test_the_readme_names_the_model_file_it_came_from(tmp_path: Path) -> None:
    """models/<file> only for a shipped robot; a copy elsewhere is named by its own name (no
    path: generated bytes are the same on every machine)."""
    from smcgen.codegen.generate import generate
    from smcgen.derive.model import load_model

    assert "from `models/ets_marse.toml`" in generate(model("ets_marse")).files["README.md"]
    mine = tmp_path / "my_arm.toml"
    mine.write_text(ETS.read_text())
    readme = generate(load_model(mine)).files["README.md"]
    assert "from `my_arm.toml`" in readme and "models/" not in readme.split("\n")[2]


def test_a_model_object_cannot_carry_a_path_as_its_name() -> None:
    m = model("ets_marse")
    for name in ("../../x", "a/b", "int", "math"):
        with pytest.raises(ModelError, match=r"robot\.name"):
            dataclasses.replace(m, name=name)


# ---- 9-10. model text that reaches C --------------------------------------------------------

TITLES = ["*/ int injected = 42; /*", "two\nlines", "# define X", "back\\slash", "tri??/graph",
          "Ünïcode arm", "/* nested", "tab\there", "a" * 101]


@pytest.mark.parametrize("title", TITLES)
def test_titles_that_could_break_generated_text_are_refused(tmp_path: Path, title: str) -> None:
    # A JSON string is a valid TOML basic string for all of these.
    text = BASE.replace('title = "ETS-MARSE 7-DOF upper-limb exoskeleton"',
                        f"title = {json.dumps(title, ensure_ascii=False)}")
    path = _model_file(tmp_path, text)
    out = tmp_path / "out"
    line = _one_line_exit_2(_run("generate", str(path), "--out", str(out)))
    assert "robot.title" in line
    assert not out.exists()


@pytest.mark.parametrize("name", ["int", "static", "class", "new", "sin", "main", "errno", "std",
                                  "math", "smc", "float"])
def test_robot_names_that_collide_in_c_are_refused(tmp_path: Path, name: str) -> None:
    path = _model_file(tmp_path, BASE.replace('name = "ets_marse"', f'name = "{name}"', 1))
    line = _one_line_exit_2(_run("generate", str(path), "--out", str(tmp_path / "out")))
    assert "robot.name" in line and name in line


def test_a_model_file_name_is_sanitised_in_generated_comments(tmp_path: Path) -> None:
    path = _model_file(tmp_path, BASE, name="x*-evil.toml")
    files = generate(load_model(path)).files
    assert "x_-evil.toml" in files["ets_marse.h"].splitlines()[0]
    assert all("*-evil" not in text for text in files.values())


# ---- 11-13. input that ends in one line and exit 2 -------------------------------------------

def test_hostile_inputs_end_in_one_line(tmp_path: Path) -> None:
    huge = _model_file(tmp_path, BASE.replace("mass = 0.4", "mass = " + "9" * 5000, 1), "huge.toml")
    deep = _model_file(tmp_path, BASE + "\nx = " + "[" * 5000 + "]" * 5000 + "\n", "deep.toml")
    fifo = tmp_path / "fifo.toml"
    os.mkfifo(fifo)
    cases = {
        "integer of 5000 digits": ["generate", str(huge)],
        "arrays nested 5000 deep": ["generate", str(deep)],
        "a FIFO as the model": ["generate", str(fifo)],
        "/dev/zero as the model": ["generate", "/dev/zero"],
        "a folder as the model": ["generate", str(tmp_path)],
        "--out naming a file": ["generate", str(ETS), "--out", str(huge)],
        "--json naming a folder": ["simulate", str(ETS), "--duration", "0.1", "--json",
                                   str(tmp_path)],
        "--csv naming a file": ["simulate", str(ETS), "--duration", "0.1", "--csv", str(huge)],
        "urdf -o naming a folder": ["urdf", str(ETS), "-o", str(tmp_path)],
        "faults on PUMA 560": ["faults", str(ROOT / "models" / "puma560.toml")],
    }
    for what, args in cases.items():
        proc = _run(*args)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, (what, proc.stderr)
        assert len(proc.stderr.strip().splitlines()) == 1, (what, proc.stderr)


@pytest.mark.parametrize("duration", ["-1", "nan", "inf", "0", "abc"])
def test_simulate_refuses_a_duration_that_is_not_positive_and_finite(duration: str) -> None:
    proc = _run("simulate", str(ETS), "--duration", duration)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert "--duration" in proc.stderr


def test_pi_in_degrees_is_refused_and_mm_scales_every_length(tmp_path: Path) -> None:
    puma = (ROOT / "models" / "puma560.toml").read_text()
    assert 'angle_unit = "deg"' in puma and "alpha = 90" in puma
    path = _model_file(tmp_path, puma.replace("alpha = 90", 'alpha = "pi/2"', 1))
    with pytest.raises(ModelError, match="uses pi, but angle_unit is"):
        load_model(path)
    # length_unit = "mm": a, d and com in mm, inertia in kg mm^2 (README, Model files).
    m_mm = load_model(_model_file(tmp_path, BASE.replace('length_unit = "m"',
                                                         'length_unit = "mm"'), "mm.toml"))
    m_m = model("ets_marse")
    assert float(m_mm.joints[2].d) == pytest.approx(float(m_m.joints[2].d) / 1000)
    assert np.allclose(m_mm.links[2].com, m_m.links[2].com / 1000)
    assert np.allclose(m_mm.links[2].inertia, m_m.links[2].inertia / 1e6)


def _chain(n: int, tau: str = "10.0", alpha: str = '"pi/2"') -> str:
    joints = "".join(f"""
[[joints]]
name = "j{i}"
type = "revolute"
alpha = {alpha}
a = 0.1
d = 0
theta_offset = 0
position_limits = [-3, 3]
velocity_limit = 2.0
torque_limit = {tau}
armature = 0.01
friction = {{ viscous = 0.1, coulomb = 0.1 }}
source = {{ geometry = "test", limits = "test", armature = "test", friction = "test" }}
""" for i in range(n))
    links = "".join(f"""
[[links]]
name = "l{i}"
mass = 1.0
com = [0.05, 0, 0]
inertia = [[0.01, 0, 0], [0, 0.01, 0], [0, 0, 0.01]]
source = {{ mass = "test", com = "test", inertia = "test" }}
""" for i in range(n))
    return f"""format = 1
[robot]
name = "chain"
title = "test chain"
dh_convention = "standard"
angle_unit = "rad"
length_unit = "m"
gravity = [0, 0, -9.81]
gravity_source = "test"
{joints}{links}
{controller_toml()}"""


def test_chains_beyond_the_supported_size_are_refused_at_once(tmp_path: Path) -> None:
    path = _model_file(tmp_path, _chain(200))
    proc = _run("generate", str(path), "--out", str(tmp_path / "out"))
    line = _one_line_exit_2(proc)
    assert f"at most {MAX_JOINTS}" in line


def test_a_torque_limit_float_cannot_hold_is_refused(tmp_path: Path) -> None:
    line = _one_line_exit_2(_run("generate", str(_model_file(tmp_path, _chain(2, "1e-300"))),
                                 "--out", str(tmp_path / "out")))
    assert "torque_limit" in line and "float" in line


def _kinds_chain(n: int, alpha: str, prismatic: set[int]) -> str:
    """`_chain`, with the joints in `prismatic` sliding (limits in m, a force limit)."""
    text = _chain(n, alpha=alpha)
    parts = text.split("[[joints]]")
    for i in prismatic:
        parts[i + 1] = (parts[i + 1].replace('type = "revolute"', 'type = "prismatic"')
                        .replace("position_limits = [-3, 3]", "position_limits = [-0.5, 0.5]")
                        .replace("torque_limit =", "force_limit ="))
    return "[[joints]]".join(parts)


def _build_everything(tmp_path: Path, text: str, opt: str = "-O2") -> Path:
    """Generate, compile every source under -Werror in double and float, and build the
    simulator's plant and native loop (as `smcgen simulate` does)."""
    from smcgen.simulate.c_plant import build

    model = load_model(_model_file(tmp_path, text))
    out = tmp_path / "chain"
    output.write(generate(model).files, out, "chain")
    from concurrent.futures import ThreadPoolExecutor

    def compile_one(job: tuple[Path, list[str]]) -> tuple[str, list[str], int, str]:
        src, flags = job
        p = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", opt,
                            *flags, "-c", str(src), "-o", os.devnull, f"-I{out}"],
                           capture_output=True, text=True)
        return src.name, flags, p.returncode, p.stderr[-2000:]

    jobs = [(src, flags) for flags in ([], ["-DSMC_USE_FLOAT", "-Wdouble-promotion"])
            for src in sorted(out.glob("*.c"))]
    with ThreadPoolExecutor(2) as pool:
        failed = [r for r in pool.map(compile_one, jobs) if r[2] != 0]
    assert not failed, failed
    build(model, out)  # raises a one-line ModelError naming the file and line if not
    return out


@pytest.mark.parametrize("n, alpha, prismatic", [
    (1, '"pi/2"', set()), (1, "0", set()), (1, "0", {0}), (3, "0", set()), (2, '"pi/2"', {1})],
    ids=["one joint", "one vertical joint (G0 = 0, the plant reads neither q nor qd)",
         "one vertical slider", "axes parallel to gravity (G0 = 0)", "revolute-prismatic"])
def test_degenerate_robots_build_clean(tmp_path: Path, n: int, alpha: str,
                                       prismatic: set[int]) -> None:
    """Kernels and the simulator's plant that do not read an input (C0 of one joint, G0 of a
    SCARA-like arm, the plant of one vertical joint) still compile under -Werror; before, the
    plant of a one-joint pendulum did not, and `smcgen simulate` ended in a traceback."""
    out = _build_everything(tmp_path, _kinds_chain(n, alpha, prismatic))
    if alpha == "0" and not prismatic:
        assert "(void)q;" in (out / "chain_G0.c").read_text()


@pytest.mark.slow
@pytest.mark.parametrize("n", [2, 4, 8, 13, 20])
def test_every_size_builds_clean(tmp_path: Path, n: int) -> None:
    """1 to 20 joints, revolute and prismatic mixed (every third joint slides), every source
    and the native loop under the project's warnings."""
    _build_everything(tmp_path, _kinds_chain(n, '"pi/2"', set(range(2, n, 3))),
                      "-O2")




@pytest.mark.parametrize("command", ["simulate", "teach", "pil", "actuators", "campaign",
                                     "identify-loop"])
@pytest.mark.parametrize("duration", ["1e-9", "0.0005"])
def test_a_run_too_short_to_measure_is_refused(command: str, duration: str) -> None:
    """Fewer than bounds.MIN_SAMPLES samples: one line, exit 2 (teach divided by a zero force,
    and teach and pil reduced empty arrays, in tracebacks)."""
    line = _one_line_exit_2(_run(command, "ets_marse", "--duration", duration))
    assert "--duration" in line and "at least 20" in line
