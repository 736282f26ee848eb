"""Trust, tested as classes: every identifier, every outside string, every file smcgen writes,
every reader, every C entry point that refuses, and the code every command runs.

Each test generates its cases from the class (all names through one rule, all output commands,
all umasks, every kill point of a generate run, every refusing entry point), and each failed on
the main before the fix (issue 24).
"""

from __future__ import annotations

import contextlib
import ctypes
import dataclasses
import os
import shutil
import stat
import subprocess
import sys
import tomllib
from pathlib import Path

import numpy as np
import pytest
from smcgen.bindings.runtime import Controller, check_generated, load, py_name
from smcgen.codegen.generate import generate
from smcgen.contract import APPROACH, ESTIMATOR_GAINS, Gain
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.derive.names import is_identifier, robot_name_problem, toml_string
from smcgen.fileio import atomic
from smcgen.fileio import folder as output
from smcgen.laws import gains_of_set, law_set

from .support import ROOT, model, out_of_range

ETS = ROOT / "models" / "ets_marse.toml"
CLI = [sys.executable, "-m", "smcgen.cli"]


def _run(*args: str, cwd: Path | None = None, timeout: float = 300,
         umask: int | None = None) -> subprocess.CompletedProcess:
    pre = (lambda: os.umask(umask)) if umask is not None else None
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=timeout,
                          cwd=cwd, preexec_fn=pre)


def _one_line_exit_2(proc: subprocess.CompletedProcess) -> str:
    assert proc.returncode == 2, proc.stdout[-2000:] + proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    return lines[0]


# ---- identifiers: the whole string, through one rule --------------------------------------

# What `^...$` with `match` let through (a trailing newline) and its relatives.
BAD_NAMES = ["ets_marse\n", "ets_marse\r\n", "ets_marse\r", " ets_marse", "ets_marse ",
             "ets\nmarse", "ets_marse\x00", "étoile", "ets-marse", "Ets", "1arm", "", "a" * 33]


@pytest.mark.parametrize("name", BAD_NAMES, ids=[repr(n) for n in BAD_NAMES])
def test_no_identifier_but_a_whole_one_passes(name: str) -> None:
    assert not is_identifier(name)
    assert robot_name_problem(name)


@pytest.mark.parametrize("field", ["robot", "joint", "link", "constant"])
def test_a_model_file_with_a_name_ending_in_a_newline_is_refused(tmp_path: Path,
                                                                  field: str) -> None:
    text = ETS.read_text()
    if field == "robot":
        text = text.replace('name = "ets_marse"', 'name = "ets_marse\\n"', 1)
    elif field == "joint":
        name = model("ets_marse").joints[0].name
        text = text.replace(f'name = "{name}"', f'name = "{name}\\n"', 1)
    elif field == "link":
        name = model("ets_marse").links[0].name
        text = text.replace(f'name = "{name}"', f'name = "{name}\\n"', 1)
    else:
        text = text.replace("[constants]", '[constants."d_x\\n"]\nvalue = 1\nsource = "t"\n'
                            "[constants]", 1)
    assert text != ETS.read_text()
    path = tmp_path / "m.toml"
    path.write_text(text)
    with pytest.raises(ModelError):
        load_model(path)


@pytest.mark.parametrize("command", ["import", "identify"])
def test_a_name_option_ending_in_a_newline_is_refused(tmp_path: Path, command: str) -> None:
    if command == "import":
        urdf = tmp_path / "a.urdf"
        assert _run("urdf", "puma560", "-o", str(urdf)).returncode == 0
        args = ["import", str(urdf), "-o", str(tmp_path / "x.toml"), "--name", "arm\n"]
    else:
        args = ["identify", "ets_marse", str(tmp_path / "none.csv"), "-o",
                str(tmp_path / "x.toml"), "--name", "arm\n"]
    _one_line_exit_2(_run(*args))
    assert not (tmp_path / "x.toml").exists()


# ---- outside strings that reach a generated file ---------------------------------------------

def _urdf(tmp_path: Path, name: str = "a.urdf") -> Path:
    path = tmp_path / name
    assert _run("urdf", "puma560", "-o", str(path)).returncode == 0
    return path


def test_a_urdf_file_name_cannot_inject_toml(tmp_path: Path) -> None:
    src = _urdf(tmp_path)
    evil = tmp_path / 'x\n[controller]\nsample_time = 1\n#.urdf'
    src.rename(evil)
    out = tmp_path / "m.toml"
    proc = _run("import", str(evil), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    doc = tomllib.loads(out.read_text())
    assert "controller" not in doc
    assert load_model(out).controller is None


@pytest.mark.parametrize("text", ["plain", "é accent", "emoji \U0001F600", 'quote " back \\',
                                  "tab\tnewline\n", "\x7f del"])
def test_outside_text_is_a_valid_toml_string(text: str) -> None:
    assert tomllib.loads(f"x = {toml_string(text)}")["x"] == text


def test_non_bmp_urdf_names_import_as_valid_toml(tmp_path: Path) -> None:
    src = _urdf(tmp_path)
    text = src.read_text()
    first_link = text.split('<link name="', 1)[1].split('"', 1)[0]
    src.write_text(text.replace(f'"{first_link}"', '"l\U0001F600nk"'))
    out = tmp_path / "m.toml"
    proc = _run("import", str(src), "-o", str(out))
    assert proc.returncode == 0, proc.stderr
    load_model(out)


@pytest.mark.parametrize("kind", ["link", "joint"])
def test_a_urdf_naming_an_element_twice_is_refused(tmp_path: Path, kind: str) -> None:
    src = _urdf(tmp_path)
    text = src.read_text()
    names = [part.split('"', 1)[0] for part in text.split(f'<{kind} name="')[1:]]
    a, b = names[1], names[2]
    src.write_text(text.replace(f'<{kind} name="{b}"', f'<{kind} name="{a}"', 1))
    line = _one_line_exit_2(_run("import", str(src), "-o", str(tmp_path / "m.toml")))
    assert a in line and "name" in line
    assert not (tmp_path / "m.toml").exists()


# ---- files smcgen writes: the umask's mode, never a file of the user's -------------------

def _outputs(tmp_path: Path) -> dict[str, list[str]]:
    """Every command that writes one named file, with the arguments that make it."""
    urdf = _urdf(tmp_path, "src.urdf")
    return {
        "urdf": ["urdf", "puma560", "-o"],
        "mjcf": ["mjcf", "stanford", "-o"],
        "import": ["import", str(urdf), "-o"],
    }


@pytest.mark.parametrize("umask", [0o022, pytest.param(0o027, marks=pytest.mark.slow),
                                   pytest.param(0o002, marks=pytest.mark.slow)])
def test_written_files_follow_the_umask(tmp_path: Path, umask: int) -> None:
    expected = 0o666 & ~umask
    gen = tmp_path / "gen"
    assert _run("generate", "puma560", "--out", str(gen), umask=umask).returncode == 0
    for path in gen.iterdir():
        assert stat.S_IMODE(path.stat().st_mode) == expected, path
    for name, args in _outputs(tmp_path).items():
        out = tmp_path / f"{name}.out"
        proc = _run(*args, str(out), umask=umask)
        assert proc.returncode == 0, proc.stderr
        assert stat.S_IMODE(out.stat().st_mode) == expected, name
    js = tmp_path / "sub" / "v.json"
    assert _run("verify", "puma560", "--generated", str(gen), "--states", "20",
                "--loop-seconds", "0.05", "--json", str(js), umask=umask).returncode == 0
    assert stat.S_IMODE(js.stat().st_mode) == expected


@pytest.mark.slow
@pytest.mark.parametrize("mode", [0o644, 0o600, 0o640])
def test_force_keeps_the_replaced_files_mode(tmp_path: Path, mode: int) -> None:
    for name, args in _outputs(tmp_path).items():
        out = tmp_path / f"{name}.out"
        out.write_text("old\n")
        out.chmod(mode)
        line = _one_line_exit_2(_run(*args, str(out), umask=0o077))
        assert "--force" in line and out.read_text() == "old\n", name
        assert _run(*args, str(out), "--force", umask=0o077).returncode == 0, name
        assert stat.S_IMODE(out.stat().st_mode) == mode, name


def _manifested(files: dict[str, str], extra: dict[str, str]) -> dict[str, str]:
    out = {**files, **extra}
    out[output.MANIFEST] = output.manifest_text(out, "ets_marse")
    return out


@pytest.fixture(scope="module")
def ets_files() -> dict[str, str]:
    return generate(model("ets_marse")).files


def test_a_banner_in_a_users_file_does_not_make_it_smcgens(tmp_path: Path,
                                                           ets_files: dict[str, str]) -> None:
    out = tmp_path / "g"
    output.write(ets_files, out, "ets_marse")
    mine = {"NOTES.txt": "Generated by smcgen, then edited by me\n",
            "ets_marse_controller_patched.c": ets_files["ets_marse_controller.c"] + "/* x */\n"}
    for name, text in mine.items():
        (out / name).write_text(text)
    output.write(ets_files, out, "ets_marse")
    for name, text in mine.items():
        assert (out / name).read_text() == text


@pytest.mark.parametrize("which", ["still generated", "no longer generated"])
def test_a_listed_file_edited_since_is_refused_untouched(tmp_path: Path, which: str,
                                                         ets_files: dict[str, str]) -> None:
    out = tmp_path / "g"
    old = _manifested(ets_files, {"ets_marse_old.c": "/* Generated by smcgen */\n"})
    output.write(old, out, "ets_marse")
    name = "ets_marse_G0.c" if which == "still generated" else "ets_marse_old.c"
    (out / name).write_text("/* my fix */\n")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    with pytest.raises(ModelError, match="changed since smcgen wrote it"):
        output.write(ets_files, out, "ets_marse")
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_a_folder_of_another_robots_code_without_a_manifest_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "g"
    output.write(generate(model("puma560")).files, out, "puma560")
    (out / output.MANIFEST).unlink()  # as written before manifests existed
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    line = _one_line_exit_2(_run("generate", str(ETS), "--out", str(out)))
    assert "puma560" not in line or "ets_marse" in line
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


@pytest.fixture(scope="module")
def versions(ets_files: dict[str, str]) -> list[dict[str, str]]:
    """Three generations of a folder: v1, v2 (other contents, one file more), v1 again."""
    v2 = {n: t + "\n" for n, t in ets_files.items() if n != output.MANIFEST}
    v2 = _manifested(v2, {"ets_marse_extra.c": "/* Generated by smcgen: extra */\n"})
    return [ets_files, v2]


class _Dying:
    """Counts the file operations of a run and interrupts it at the k-th."""

    def __init__(self, kill_at: int) -> None:
        self.kill_at, self.calls = kill_at, 0

    def wrap(self, real):
        def wrapper(*args, **kwargs):
            self.calls += 1
            if self.calls == self.kill_at:
                raise KeyboardInterrupt
            return real(*args, **kwargs)
        return wrapper


def test_a_generate_killed_at_any_point_is_repaired_by_the_next(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, versions: list[dict[str, str]]) -> None:
    """Every point a run can die at (each rename, each removal), v1 -> killed v2 -> v1 or v2:
    the next run succeeds, leaves no temporary file and `--check` is clean."""
    v1, v2 = versions
    steps = len(v2) + 2  # the pending manifest, every file, the final manifest, a removal
    real_replace, real_unlink = os.replace, Path.unlink
    for kill_at in range(1, steps + 1):
        for repair in (v1, v2):
            out = tmp_path / f"g{kill_at}_{len(repair)}"
            output.write(v1, out, "ets_marse")
            (out / "user.c").write_text("mine\n")
            dying = _Dying(kill_at)
            monkeypatch.setattr(atomic.os, "replace", dying.wrap(real_replace))
            monkeypatch.setattr(Path, "unlink", dying.wrap(real_unlink))
            with contextlib.suppress(KeyboardInterrupt):
                output.write(v2, out, "ets_marse")
            monkeypatch.undo()
            # a temporary file left behind, as a kill between write and rename leaves one
            (out / ".ets_marse_G0.c.abcd1234.tmp").write_text("half")
            output.write(repair, out, "ets_marse")
            assert output.stale_diff(repair, out).replace(
                f"{out / 'user.c'}: stray file, not generated for this model\n", "") == "", \
                (kill_at, len(repair))
            assert (out / "user.c").read_text() == "mine\n"


def test_urdf_and_mjcf_refuse_an_existing_file(tmp_path: Path) -> None:
    for name, args in _outputs(tmp_path).items():
        out = tmp_path / f"{name}.keep"
        out.write_text("mine\n")
        _one_line_exit_2(_run(*args, str(out)))
        assert out.read_text() == "mine\n", name


# ---- readers: a regular file of bounded size, or one line --------------------------------

def _special(tmp_path: Path, kind: str) -> str:
    if kind == "fifo":
        path = tmp_path / "pipe"
        os.mkfifo(path)
        return str(path)
    if kind == "dev-zero":
        return "/dev/zero"
    if kind == "folder":
        (tmp_path / "dir").mkdir()
        return str(tmp_path / "dir")
    path = tmp_path / "bom.csv"  # a spreadsheet's byte-order mark before the header
    path.write_bytes(b"\xef\xbb\xbfnot,the,header\n1,2,3\n")
    return str(path)


READERS = {
    "model": lambda f, d: ["generate", f, "--out", str(d / "g")],
    "urdf": lambda f, d: ["import", f, "-o", str(d / "m.toml")],
    "trajectory": lambda f, d: ["record", "ets_marse", f, "-o", str(d / "r.csv")],
    "recording": lambda f, d: ["identify", "ets_marse", f, "-o", str(d / "i.toml")],
    "scenario": lambda f, d: ["simulate", "ets_marse", "--scenario", f, "--duration", "0.01"],
}


@pytest.mark.parametrize("kind", ["fifo", "dev-zero", "folder", "bom"])
@pytest.mark.parametrize("reader", list(READERS))
def test_every_reader_refuses_what_is_not_its_file(tmp_path: Path, reader: str,
                                                   kind: str) -> None:
    line = _one_line_exit_2(_run(*READERS[reader](_special(tmp_path, kind), tmp_path),
                                 timeout=60))
    assert "\\ufeff" not in line and "\ufeff" not in line
    assert sorted(p.name for p in tmp_path.iterdir()) in (["pipe"], ["dir"], ["bom.csv"], [])


# ---- C: a refused call changes nothing ---------------------------------------------------

def _bytes(state: ctypes.Structure) -> bytes:
    return ctypes.string_at(ctypes.addressof(state), ctypes.sizeof(state))


@pytest.mark.parametrize("precision", ["double", "float"])
def test_every_refused_call_leaves_the_state_as_it_was(precision: str) -> None:
    m = model("ets_marse")
    ctrl = Controller(load(m, precision))
    q0 = 0.5 * (m.q_min + m.q_max)
    assert ctrl.init(q0) >= 0
    z = np.zeros(m.n)
    for k in range(5):  # some memory in the state
        ctrl.step(q0 + 1e-3 * k, (q0, z, z, z))
    lib, dt = ctrl.lib, ctrl.lib.dtype
    bad_q = []
    for value in (np.nan, np.inf, -np.inf):
        for j in (0, m.n - 1):
            q = q0.copy()
            q[j] = value
            bad_q.append(np.ascontiguousarray(q, dtype=dt))
    bad_gains = []
    # every gain of every law the controller holds (the registry), out of its range, and the
    # shared ones
    law_gains = [(py_name(g.name), value)
                 for g in gains_of_set(law_set(m.controller.laws)) for value in out_of_range(g)]
    assert len({f for f, _ in law_gains}) >= 12  # four laws' gains
    for field, value in (*law_gains, ("tau_max", 1e9), ("td", 0.0), ("lowpass_zeta", 0.0),
                         ("max_missed", -1), ("law", 99)):
        g = lib.default_gains()
        arr = getattr(g, field)
        if isinstance(arr, int | float):
            setattr(g, field, value)
        else:
            arr[0] = value
        bad_gains.append((field, g))
    calls = [(f"reset(q with {q[np.isfinite(q) == 0][0]})",
              lambda q=q: lib.fn("reset")(ctypes.byref(ctrl.state), lib._ptr(q))) for q in bad_q]
    calls += [(f"set_gains({f})", lambda g=g: lib.fn("set_gains")(ctypes.byref(ctrl.state),
                                                                 ctypes.byref(g)))
              for f, g in bad_gains]
    calls += [(f"init({f})", lambda g=g: lib.fn("init")(ctypes.byref(ctrl.state),
                                                       ctypes.byref(g), lib._ptr(
                                                           np.ascontiguousarray(q0, dt))))
              for f, g in bad_gains]
    good = lib.default_gains()
    calls += [("init(q NaN)", lambda q=q: lib.fn("init")(ctypes.byref(ctrl.state),
                                                        ctypes.byref(good), lib._ptr(q)))
              for q in bad_q[:1]]
    for label, call in calls:
        before = _bytes(ctrl.state)
        assert call() < 0, label
        assert _bytes(ctrl.state) == before, label
    # the documented recovery: ERR_TIMEOUT, a reset that sees a glitch, then a good reset
    for _ in range(int(lib.default_gains().max_missed) + 2):
        status, _tau = ctrl.step(bad_q[0], (q0, z, z, z))
    assert status == lib.status["ERR_TIMEOUT"]
    assert lib.fn("reset")(ctypes.byref(ctrl.state), lib._ptr(bad_q[0])) == \
        lib.status["ERR_NONFINITE"]
    assert lib.fn("reset")(ctypes.byref(ctrl.state),
                           lib._ptr(np.ascontiguousarray(q0, dt))) >= 0
    assert ctrl.step(q0, (q0, z, z, z))[0] >= 0


def _edge_values(bounds: tuple[float, ...], dtype: type) -> list[np.ndarray]:
    """Every value a range test can get wrong, in `dtype`: each finite bound, its neighbours
    and its negative, both zeros, the subnormal and normal ends, the largest finite values, the
    infinities, and quiet and signalling NaNs of both signs."""
    f = np.dtype(dtype).type
    info = np.finfo(dtype)
    tiny = np.nextafter(f(0), f(1))
    out = [f(0), -f(0), tiny, -tiny, info.tiny, -info.tiny, info.max, -info.max,
           f(np.inf), -f(np.inf), f(1), -f(1), f(0.75), f(1e-3)]
    for b in bounds:
        if np.isfinite(b):
            out += [f(b), np.nextafter(f(b), f(np.inf)), np.nextafter(f(b), -f(np.inf)), -f(b)]
    bits = np.dtype(f"u{np.dtype(dtype).itemsize}")
    exp = int(np.array(np.inf, dtype).view(bits))
    sign = 1 << (8 * bits.itemsize - 1)
    quiet = 1 << (info.nmant - 1)
    for nan in (exp | quiet, exp | quiet | sign, exp | 1, exp | 1 | sign):
        out.append(np.array(nan, dtype=bits).view(dtype)[()])
    return [np.array(v, dtype=dtype) for v in out]


def _with(lib, base, field: str, joint: int, value: np.ndarray):
    """A copy of the gains `base` with one element's bits replaced (a NaN's payload kept)."""
    g = lib.Gains.from_buffer_copy(base)
    offset = getattr(lib.Gains, field).offset + joint * value.itemsize
    ctypes.memmove(ctypes.addressof(g) + offset, value.tobytes(), value.itemsize)
    return g


@pytest.mark.parametrize("precision", ["double", "float"])
def test_gains_valid_is_each_gains_range_on_its_edges(precision: str) -> None:
    """The C range test (keys of the representation's order) against each range as the laws
    declare it, on its edges in the build's precision. set_gains accepts exactly the values
    every range holds; step, re-checking gains written into the state directly, refuses exactly
    an out-of-range gain it reads: a shared one, or one of the running law's, under each law."""
    m = model("ets_marse")
    lib = load(m, precision)
    ctrl = Controller(lib)
    q0 = 0.5 * (m.q_min + m.q_max)
    assert ctrl.init(q0) >= 0
    dt, z = lib.dtype, np.zeros(m.n)
    bad = lib.status["ERR_BAD_GAINS"]
    base = lib.default_gains()
    held = law_set(m.controller.laws)
    reads = {law.code: {py_name(g.name) for g in law.gains} |
             ({"blend_time"} if law.kind == "torque" else set()) for law in held}
    shared = ("td", "lowpass_hz", "lowpass_zeta", "tau_max", *(g.name for g in APPROACH))
    # each range as a Gain declares it (its `problem` is the model reader's test); the shared
    # gains' ranges are the controller's, tau_max's up to each joint's drive limit
    ranges = [(g, (0, m.n - 1) if g.per_joint else (0,)) for g in gains_of_set(held)]
    ranges += [(g, (0,)) for g in ESTIMATOR_GAINS]
    ranges += [(Gain("tau_max", "", "", high=float(dt(lim)), high_closed=True), (j,))
               for j, lim in ((0, m.tau_max[0]), (m.n - 1, m.tau_max[-1]))]
    cases = 0
    for gain, joints in ranges:
        field = py_name(gain.name)
        for joint in joints:
            for value in _edge_values((gain.low, gain.high), dt):
                g = _with(lib, base, field, joint, value)
                v = float(value)
                expect = gain.problem(v, (precision,)) is None
                if field in ("td", "lowpass_hz"):  # and the cutoff below Nyquist
                    hz, td = (dt(v), dt(base.td)) if field == "lowpass_hz" else \
                        (dt(base.lowpass_hz), dt(v))
                    with np.errstate(over="ignore"):
                        expect = expect and bool(hz * td < dt(0.5))
                label = (field, joint, value.tobytes().hex(), v)
                assert lib.fn("set_gains")(ctypes.byref(ctrl.state), ctypes.byref(base)) == 0
                status = lib.fn("set_gains")(ctypes.byref(ctrl.state), ctypes.byref(g))
                assert status == (0 if expect else bad), label
                for law in held:
                    g.law = law.code
                    ctrl.state.gains = g  # written directly, as a caller may: step re-checks
                    status, _ = ctrl.step(q0, (q0, z, z, z))
                    used = field in shared or field in reads[law.code]
                    assert (status == bad) == (used and not expect), (*label, law.name, status)
                    # a gain the range holds keeps the step's arithmetic finite: td = 1e-40
                    # in float once passed init and then refused every step (ERR_NUMERIC)
                    assert status == bad or status >= 0, (*label, law.name, status)
                ctrl.state.gains = base
                cases += 1
    assert cases > 600, cases


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_filter_states_belong_to_the_lowpass_estimator(precision: str) -> None:
    """The backward estimator neither reads nor writes the low-pass states: they stay as the
    filter left them (byte for byte) and resume when it runs again; a NaN written there reaches
    no torque under the backward estimator and is refused (ERR_NUMERIC, tau held) under the
    low-pass one."""
    m = model("ets_marse")
    lib = load(m, precision)
    est = lib.layout["estimators"]
    ctrl = Controller(lib, estimator="lowpass")
    q0 = 0.5 * (m.q_min + m.q_max)
    z = np.zeros(m.n)
    assert ctrl.init(q0) >= 0

    def run(k0: int, k1: int) -> None:
        for k in range(k0, k1):
            q = q0 + 1e-3 * np.sin(0.05 * k + np.arange(m.n))
            status, tau = ctrl.step(q, (q0, z, z, z))
            assert status >= 0 and np.all(np.isfinite(tau)), (k, status)

    def use(estimator: str) -> None:
        g = lib.Gains.from_buffer_copy(ctrl.state.gains)
        g.estimator = est[estimator]
        assert lib.fn("set_gains")(ctypes.byref(ctrl.state), ctypes.byref(g)) == 0

    run(0, 20)
    filt = bytes(ctrl.state.filt)
    assert any(filt) and np.all(np.isfinite(ctrl.field("filt")))
    use("backward")
    run(20, 40)
    assert bytes(ctrl.state.filt) == filt
    use("lowpass")
    run(40, 41)
    assert bytes(ctrl.state.filt) != filt
    ctrl.state.filt[3] = float("nan")  # a caller's stray write
    status, _ = ctrl.step(q0, (q0, z, z, z))
    assert status == lib.status["ERR_NUMERIC"]
    use("backward")
    run(41, 45)  # the states are not the backward estimator's: its torque is unaffected
    assert np.isnan(ctrl.field("filt")[3])


# ---- the code a command runs is the model's -------------------------------------------------

@pytest.fixture(scope="module")
def stale(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """A copy of ETS-MARSE's model, its code generated, then the model's gains changed."""
    d = tmp_path_factory.mktemp("stale")
    path = d / "ets_marse.toml"
    text = ETS.read_text()
    path.write_text(text)
    (d / "scenarios").mkdir()
    (d / "scenarios" / "ets_marse.toml").write_text(
        (ROOT / "models" / "scenarios" / "ets_marse.toml").read_text())
    gen = d / "gen"
    output.write(generate(load_model(path)).files, gen, "ets_marse")
    changed = text.replace("\nk = 15", "\nk = 14", 1)
    assert changed != text
    path.write_text(changed)
    return path, gen


@pytest.mark.parametrize("command", ["simulate", "faults", "verify", "record", "campaign",
                                     "fuzz", "bench"])
@pytest.mark.slow
def test_every_command_that_runs_code_refuses_code_of_another_model(
        tmp_path: Path, stale: tuple[Path, Path], command: str) -> None:
    path, gen = stale
    args = {"simulate": ["--duration", "0.05"], "faults": [], "verify": ["--states", "10"],
            "record": [str(tmp_path / "none.csv"), "-o", str(tmp_path / "r.csv"),
                       "--controller", "nsotsmc"],
            "campaign": ["--runs", "1", "--out", str(tmp_path / "c")],
            "fuzz": ["--seconds", "1", "--work", str(tmp_path / "fz")], "bench": ["--quick"]}
    cmd = [command, str(path), *args[command], "--generated", str(gen)]
    if command == "record":  # the trajectory is read first; give it one
        traj = tmp_path / "none.csv"
        assert _run("excite", str(ETS), "-o", str(traj), "--period", "5", "--periods", "1",
                    "--harmonics", "3", "--iterations", "3").returncode == 0
    line = _one_line_exit_2(_run(*cmd))
    assert "not generated from" in line and "regenerate" in line
    assert not (tmp_path / "c").exists() and not (tmp_path / "r.csv").exists()


def test_a_file_edited_in_the_folder_is_refused(tmp_path: Path,
                                                ets_files: dict[str, str]) -> None:
    gen = tmp_path / "gen"
    output.write(ets_files, gen, "ets_marse")
    assert len(check_generated(model("ets_marse"), gen)) == 64
    path = gen / "ets_marse_controller.c"
    path.write_text(path.read_text().replace("R(0.0)", "R(0.5)", 1))
    with pytest.raises(ModelError, match="changed since smcgen wrote it"):
        check_generated(model("ets_marse"), gen)


def test_the_firmware_folder_is_verified_with_what_it_holds(tmp_path: Path) -> None:
    from smcgen import api
    from smcgen.testing import assert_equivalent

    fw = api.generate("ets_marse", tmp_path / "fw", kernels="controller")
    report = api.verify("ets_marse", fw, states=50, loop_seconds=0.1)
    assert report["passed"]
    names = {c["name"].split()[1] for c in report["checks"] if c["name"].startswith("kernel")}
    assert names == {"G0", "ctrl_dyn", "M0", "C0qd"}  # what its four laws call
    assert any("dC0dt" in line for line in report["skipped"])
    assert_equivalent("ets_marse", fw, states=20, loop_seconds=0.05)
    m = dataclasses.replace(model("ets_marse"))
    assert check_generated(m, fw)


# ---- the data a reader refuses before any work -------------------------------------------

def _recording_csv(path: Path, t: np.ndarray, tau: float) -> None:
    m = model("ets_marse")
    q0 = 0.5 * (m.q_min + m.q_max)
    names = [j.name for j in m.joints]
    rows = ["t," + ",".join(f"q_{n}" for n in names) + "," + ",".join(f"tau_{n}" for n in names)]
    for k, tk in enumerate(t):
        q = q0 + 0.1 * np.sin(0.01 * k + np.arange(m.n))
        rows.append(",".join(repr(float(x)) for x in [tk, *q, *np.full(m.n, tau)]))
    path.write_text("\n".join(rows) + "\n")


@pytest.mark.parametrize("case", ["zero torques", "subnormal sample time"])
def test_identify_refuses_data_that_would_break_the_solver(tmp_path: Path, case: str) -> None:
    data = tmp_path / "data.csv"
    if case == "zero torques":
        _recording_csv(data, np.arange(4000) * 5e-4, 0.0)
    else:
        _recording_csv(data, np.arange(4000) * 5e-320, 1.0)
    line = _one_line_exit_2(_run("identify", "ets_marse", str(data), "-o",
                                 str(tmp_path / "i.toml")))
    assert str(data) in line and not (tmp_path / "i.toml").exists()


def test_a_population_outside_its_physical_domain_is_refused(tmp_path: Path) -> None:
    from smcgen.simulate.scenario import load_scenario

    text = (ROOT / "models" / "scenarios" / "ets_marse.toml").read_text()
    for field, value in (("height", "[1.75, 0.07, -1.0, 1.95]"), ("friction", "[-0.5, 1.5]")):
        path = tmp_path / f"{field}.toml"
        path.write_text(text + f"\n[campaign]\n{field} = {value}\n")
        with pytest.raises(ModelError, match=field):
            load_scenario(model("ets_marse"), path)


@pytest.mark.skipif(os.geteuid() != 0 or shutil.which("unshare") is None,
                    reason="a full disk is made with a tmpfs mount (root)")
def test_a_full_disk_names_the_file_and_leaves_no_half(tmp_path: Path) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    out = disk / "gen"
    cmd = [*CLI, "generate", str(ETS), "--out", str(out)]
    proc = subprocess.run(["unshare", "-m", "--propagation", "private", "sh", "-c",
                           f"mount -t tmpfs -o size=48k none '{disk}' && exec \"$@\"", "sh",
                           *cmd], capture_output=True, text=True, timeout=300)
    line = _one_line_exit_2(proc)
    assert str(out) in line and "No space left" in line and ".tmp" not in line
