"""The law registry (laws/<name>/): what a law folder declares, what the model file may say of
it, and the proof that a law is one folder: a toy law from outside the package through
generate, verify, simulate and the runtime's C tests."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from smcgen.codegen.generate import generate
from smcgen.derive.errors import ModelError
from smcgen.derive.model import load_model
from smcgen.fileio.folder import write
from smcgen.laws import (
    DEFAULT_LAWS,
    KINDS,
    LAW_PATH,
    ROLES,
    LawError,
    gains_of_set,
    helpers_of_set,
    law_set,
    paper_pair,
    registry,
    spread_gains,
)

from smcgen import api

from .support import ROOT, out_of_range, with_laws

FIXTURES = ROOT / "tests" / "fixtures" / "laws"
BUILTIN = ("nsotsmc", "sosmc", "computed_torque", "teach")


def test_the_builtin_laws_are_declared_once_and_consistently() -> None:
    laws = registry()
    assert set(BUILTIN) <= set(laws) and DEFAULT_LAWS == ("nsotsmc", "sosmc")
    codes = [law.code for law in laws.values()]
    assert len(codes) == len(set(codes))
    for law in laws.values():
        assert law.kind in KINDS and (law.folder / "step.c.j2").is_file()
        assert f"static void law_{law.name}(const law_in *x, real out[N])" in law.fragment
        for g in law.gains:
            assert g.default is None or g.problem(g.default) is None, (law.name, g.name)
            for bad in out_of_range(g):
                assert g.problem(bad), (law.name, g.name, bad)
    # the paper's two share their gains: one phi, lambda, k in the struct
    names = [g.name for g in gains_of_set(law_set(("nsotsmc", "sosmc")))]
    assert names == ["phi", "lambda", "k", "beta", "approach_rate", "approach_speed"]
    # a torque law brings the blend time of the bumpless switch; every set the approach's gains
    assert [g.name for g in gains_of_set(law_set(("teach",)))][-3:] == [
        "blend_time", "approach_rate", "approach_speed"]
    # what the tools read instead of names: the paper's pair is the default set, by its roles
    assert paper_pair() == DEFAULT_LAWS
    builtin = [laws[name] for name in BUILTIN]
    for role in ROLES:
        assert sum(law.role == role for law in builtin) == 1, role
    assert spread_gains(law_set(DEFAULT_LAWS)) == ("phi", "lambda", "k")
    assert helpers_of_set(law_set(("computed_torque",))) == ()
    assert helpers_of_set(law_set(("teach", "nsotsmc"))) == ("sign_of",)


@pytest.mark.parametrize("extra, fragment, match", [
    ('switching="kq"', "", "switching 'kq' must name a per-joint gain of a rate law"),
    ('spread=("ks",)', "", "spread 'ks' must name a per-joint gain"),
    ('spread=("kq", "kq")', "", "spread 'kq' must name a per-joint gain of the law, once"),
    ('role="winner"', "", "role 'winner' is not one of proposed, baseline"),
    ('helpers=("memcpy",)', "", "helper 'memcpy' is not one of the shared step's"),
    ("", "static void law_toy(const law_in *x, real out[N]) { out[0] = sign_of(x->q[0]); }\n",
     "calls sign_of\\(\\) but the law does not declare it"),
])
def test_a_declaration_the_tools_would_misread_is_refused(tmp_path: Path, monkeypatch,
                                                          extra: str, fragment: str,
                                                          match: str) -> None:
    """switching, spread, role and helpers each name something real, or the law does not load
    (a torque law's switching gain, a spread over a scalar, a helper called undeclared)."""
    body = f"""\
from smcgen.laws import Gain, Law
LAW = Law(name="toy", code=90, title="t", kind="torque",
          gains=(Gain("kq", "1", "d", default=1.0), Gain("ks", "1", "d", default=1.0,
                                                         per_joint=False)),
          kernels=(), reference=lambda x: None, {extra})
"""
    _law_folder(tmp_path, "toy", body, fragment)
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match=match):
        registry()


def test_a_comment_naming_a_helper_is_no_call(tmp_path: Path, monkeypatch) -> None:
    _law_folder(tmp_path, "toy", _LAW.format(name="toy", code=90, kind="torque", gains=""),
                "/* not sign_of(x): a comment */\n"
                "static void law_toy(const law_in *x, real out[N]) { (void)x; (void)out; }\n")
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    assert registry()["toy"].helpers == ()


def test_a_law_folder_of_the_fragments_former_name_still_loads(tmp_path: Path,
                                                               monkeypatch) -> None:
    """A user's law written when the fragment was `step.c` loads as before, its errors naming
    that file; a folder holding both names is refused, since which one generates is a guess."""
    folder = _law_folder(tmp_path, "toy", _LAW.format(name="toy", code=90, kind="torque",
                                                      gains=""), "/* nothing */\n")
    (folder / "step.c.j2").rename(folder / "step.c")
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match="defines no static void law_toy") as info:
        registry()
    assert str(folder / "step.c") + ":" in str(info.value)
    (folder / "step.c").write_text("static void law_toy(const law_in *x, real out[N]) "
                                   "{ (void)x; (void)out; }\n")
    assert registry()["toy"].fragment_path == folder / "step.c"
    (folder / "step.c.j2").write_text((folder / "step.c").read_text())
    with pytest.raises(LawError, match=r"holds both step\.c\.j2 and step\.c ") as info:
        registry()
    assert str(folder) in str(info.value)


@pytest.mark.parametrize("laws", [("nsotsmc", "sosmc"), ("sosmc",), ("computed_torque",),
                                  ("teach", "nsotsmc"), ("pid_gravity", "nsotsmc"),
                                  ("pid_gravity",)])
def test_every_law_goes_through_the_spread_by_what_it_declares(tmp_path: Path, monkeypatch,
                                                                laws: tuple[str, ...]) -> None:
    """A campaign's --gain-spread draws a factor per joint for each gain the set's laws declare
    in `spread` (the package's laws and one from SMCGEN_LAW_PATH), and refuses, naming the
    option, a set that declares none (it scaled phi, lambda and k by name, and a set without
    them ended in an AttributeError)."""
    from smcgen.derive.errors import ModelError
    from smcgen.simulate.population import draw
    from smcgen.simulate.scenario import load_scenario

    monkeypatch.setenv(LAW_PATH, str(FIXTURES))
    m = with_laws("ets_marse", laws, tmp_path) if "pid_gravity" not in laws else \
        _with_fixture_law(laws, tmp_path)
    sc = load_scenario(m)
    names = spread_gains(law_set(laws))
    if not names:
        with pytest.raises(ModelError, match=r"--gain-spread.*Law\.spread"):
            draw(m, sc, sc.population, 1, 0, gain_spread=0.2)
        return
    d = draw(m, sc, sc.population, 1, 0, gain_spread=0.2)
    assert d.gain_scale is not None and tuple(d.gain_scale) == names
    for row in d.gain_scale.values():
        assert row.shape == (m.n,) and np.all(np.abs(row - 1) <= 0.2)
    assert {f"gain_{name}_1" for name in names} <= set(d.columns())
    assert draw(m, sc, sc.population, 1, 0).gain_scale is None


def _with_fixture_law(laws: tuple[str, ...], folder: Path):
    import tomlkit
    from smcgen.derive.model import load_model

    src = with_laws("ets_marse", tuple(x for x in laws if x != "pid_gravity") or ("nsotsmc",),
                    folder / "base")
    doc = tomlkit.parse(Path(src.path).read_text())
    doc["controller"]["laws"] = list(laws)
    doc["controller"]["pid_gravity"] = {"kp": 150.0, "kd": 15.0, "ki": 40.0}
    for key in ("phi", "lambda", "k", "beta"):
        if "nsotsmc" not in laws and key in doc["controller"]:
            del doc["controller"][key]
    path = folder / "ets_marse.toml"
    path.write_text(tomlkit.dumps(doc))
    return load_model(path)


def test_the_loop_scales_the_gains_the_draw_names(tmp_path: Path) -> None:
    """The C loop applies a draw's factors to the gains they name, and only those."""
    from smcgen.simulate.c_plant import CLoop
    from smcgen.simulate.scenario import load_scenario
    from smcgen.simulate.world import build_world

    from .support import model

    m = model("ets_marse")
    sc = load_scenario(m)
    world = build_world(m, sc.world, sc.cases[0])
    loop = CLoop(m, ROOT / "generated" / m.name)  # the shipped folder, from any folder
    n = m.n
    base = loop.run(world, sc.exercise, "nsotsmc", duration=0.2)
    ones = loop.run(world, sc.exercise, "nsotsmc", duration=0.2,
                    gain_scale={"k": np.ones(n)})
    assert np.array_equal(base.tau, ones.tau)
    more = loop.run(world, sc.exercise, "nsotsmc", duration=0.2,
                    gain_scale={"k": np.full(n, 1.5)})
    assert not np.array_equal(base.tau, more.tau)
    beta = loop.run(world, sc.exercise, "nsotsmc", duration=0.2,
                    gain_scale={"beta": np.full(n, 1.2)})
    assert not np.array_equal(base.tau, beta.tau)


def _law_folder(root: Path, name: str, body: str, fragment: str = "") -> Path:
    folder = root / name
    folder.mkdir(parents=True)
    (folder / "__init__.py").write_text(textwrap.dedent(body))
    (folder / "step.c.j2").write_text(fragment or f"static void law_{name}(const law_in *x, "
                                               "real out[N]) { (void)x; (void)out; }\n")
    return folder


_LAW = """\
from smcgen.laws import Gain, Law
LAW = Law(name={name!r}, code={code}, title="t", kind={kind!r}, gains=({gains}),
          kernels=(), reference=lambda x: None)
"""


@pytest.mark.parametrize("case, body, match", [
    ("no LAW", "X = 1\n", "defines no LAW"),
    ("name not the folder's", _LAW.format(name="other", code=90, kind="torque", gains=""),
     "must be its folder's"),
    ("unknown kind", _LAW.format(name="toy", code=90, kind="speed", gains=""), "kind 'speed'"),
    ("code taken", _LAW.format(name="toy", code=0, kind="torque", gains=""),
     "already nsotsmc's"),
    ("reserved gain", _LAW.format(name="toy", code=90, kind="torque",
                                  gains='Gain("td", "s", "d"),'), "reserved"),
    ("default out of range", _LAW.format(name="toy", code=90, kind="torque",
                                         gains='Gain("kq", "1", "d", default=-1.0),'),
     "default must be positive"),
    ("code not an integer", _LAW.format(name="toy", code=20.5, kind="torque", gains=""),
     "code 20.5 is not an integer"),
    ("gain named a keyword", _LAW.format(name="toy", code=90, kind="torque",
                                         gains='Gain("int", "1", "d", default=1.0),'),
     "C or C\\+\\+ keyword"),
    ("gain named the code's type", _LAW.format(name="toy", code=90, kind="torque",
                                               gains='Gain("real", "1", "d", default=1.0),'),
     "reserved"),
    ("gain range nan", _LAW.format(name="toy", code=90, kind="torque",
                                   gains='Gain("kq", "1", "d", low=float("nan")),'),
     "low=nan"),
    ("gain range low above high", _LAW.format(name="toy", code=90, kind="torque",
                                              gains='Gain("kq", "1", "d", low=5.0, high=1.0),'),
     "low below high"),
    ("gain declared twice", _LAW.format(name="toy", code=90, kind="torque",
                                        gains='Gain("kq", "1", "d"), Gain("kq", "1", "d"),'),
     "declared twice"),
    ("sys.exit(0) at import", "import sys\nsys.exit(0)\n", "SystemExit.*may not end the process"),
    ("raises at import", "raise RuntimeError('boom')\n", "RuntimeError: boom"),
])
def test_a_bad_law_folder_is_refused_with_its_path(tmp_path: Path, monkeypatch,
                                                   case: str, body: str, match: str) -> None:
    _law_folder(tmp_path, "toy", body)
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match=match) as info:
        registry()
    assert str(tmp_path / "toy") in str(info.value), case


@pytest.mark.parametrize("folder, fragment, match", [
    ("in", "", "not a C or C\\+\\+ keyword nor one of codes, in, names"),
    ("toy", "/* nothing */\n", "defines no static void law_toy"),
    ("toy", "static void law_other(const law_in *x, real out[N]) { (void)x; (void)out; }\n",
     "defines no static void law_toy"),
])
def test_a_law_whose_c_names_cannot_work_is_refused(tmp_path: Path, monkeypatch, folder: str,
                                                    fragment: str, match: str) -> None:
    """A law named like the code's own identifiers (law_in, <ROBOT>_LAW_CODES), an empty
    step.c.j2, one defining another function: refused when the law is loaded, not as C that does
    not compile."""
    _law_folder(tmp_path, folder, _LAW.format(name=folder, code=90, kind="torque", gains=""),
                fragment)
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match=match):
        registry()


def test_a_law_calling_an_unknown_kernel_is_refused(tmp_path: Path, monkeypatch) -> None:
    from smcgen.codegen.generate import check_law_kernels

    _law_folder(tmp_path, "toy", _LAW.format(name="toy", code=90, kind="torque", gains="")
                .replace("kernels=()", 'kernels=("M9",)'))
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match="'M9' is not a kernel"):
        check_law_kernels(law_set(["toy", "nsotsmc"]))


def test_a_memory_that_collides_with_the_state_is_refused(tmp_path: Path,
                                                          monkeypatch) -> None:
    """Law 'q' with memory 'prev' would make the state field q_prev, which the state has."""
    from smcgen.codegen.c.layout import structs

    body = _LAW.format(name="q", code=90, kind="torque", gains="").replace(
        "reference=lambda x: None)",
        'reference=lambda x: None, memory=(LawMemory("prev", "rad", "d"),))').replace(
        "import Gain, Law", "import Gain, Law, LawMemory")
    _law_folder(tmp_path, "q", body)
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match="state field q_prev, which is already the state's"):
        structs(law_set(["q", "nsotsmc"]))


def test_a_second_law_of_a_name_is_refused(tmp_path: Path, monkeypatch) -> None:
    _law_folder(tmp_path, "teach", _LAW.format(name="teach", code=91, kind="torque", gains=""))
    monkeypatch.setenv(LAW_PATH, str(tmp_path))
    with pytest.raises(LawError, match="a second law named 'teach'"):
        registry()


def _controller_variant(tmp_path: Path, edit) -> Path:
    import tomlkit

    doc = tomlkit.parse((ROOT / "models" / "ets_marse.toml").read_text())
    edit(doc["controller"])
    path = tmp_path / "ets_marse.toml"
    path.write_text(tomlkit.dumps(doc))
    return path


def _refused(path: Path) -> str:
    with pytest.raises(ModelError) as info:
        load_model(path)
    return str(info.value)


def test_the_model_file_chooses_the_laws_and_their_gains(tmp_path: Path) -> None:
    def set_laws(value):
        return lambda c: c.__setitem__("laws", value)

    msg = _refused(_controller_variant(tmp_path, set_laws(["nsotsmc", "pid"])))
    assert "controller.laws" in msg and "unknown law 'pid'" in msg and "SMCGEN_LAW_PATH" in msg
    assert "without repeats" in _refused(_controller_variant(tmp_path, set_laws(["sosmc"] * 2)))
    assert "expected an array" in _refused(_controller_variant(tmp_path, set_laws("nsotsmc")))
    msg = _refused(_controller_variant(tmp_path, set_laws(["nsotsmc", "teach"])))
    assert "controller.computed_torque" in msg and "not in laws" in msg
    # every gain of every built-in law, each value it must refuse, named by its field
    held = law_set(BUILTIN)
    for law in held:
        for g in law.gains:
            for bad in out_of_range(g)[:1] + out_of_range(g)[3:]:  # NaN, the range's ends
                def edit(c, law=law, g=g, bad=bad):
                    (c[law.table] if law.table else c)[g.name] = bad
                msg = _refused(_controller_variant(tmp_path, edit))
                field = f"controller.{law.table}.{g.name}" if law.table else f"controller.{g.name}"
                assert field in msg, (field, bad, msg)


def test_a_gain_may_be_one_value_or_one_per_joint(tmp_path: Path) -> None:
    wn = [10.0, 11.0, 12.0, 13.0, 14.0, 15.0, 16.0]
    m = load_model(_controller_variant(
        tmp_path, lambda c: c["computed_torque"].__setitem__("wn", wn)))
    assert np.array_equal(m.controller.gains["wn"], wn)
    assert m.controller.gains["zeta"].shape == (7,) and m.controller.gains["blend_time"] == 0.05
    m = load_model(ROOT / "models" / "puma560.toml")  # no laws key: the paper's two
    assert m.controller.laws == DEFAULT_LAWS and "wn" not in m.controller.gains


@pytest.mark.parametrize("laws", [("computed_torque",), ("teach",), ("teach", "computed_torque"),
                                  ("sosmc",), ("nsotsmc", "teach"), BUILTIN])
def test_every_law_set_compiles_warning_free(tmp_path: Path, laws: tuple[str, ...]) -> None:
    """A firmware with any subset: only what it calls, -Werror in double, float and -Ofast."""
    gen = generate(with_laws("ets_marse", laws, tmp_path / "model"), kernels="controller")
    folder = tmp_path / "gen"
    write(gen.files, folder, "ets_marse")
    source = folder / "ets_marse_controller.c"
    for flags in ([], ["-DSMC_USE_FLOAT", "-Wdouble-promotion"], ["-Ofast"]):
        proc = subprocess.run(["gcc", "-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror",
                               "-O2", *flags, "-c", str(source), "-o", str(tmp_path / "c.o")],
                              capture_output=True, text=True)
        assert proc.returncode == 0, (laws, flags, proc.stderr[-2000:])
    text = source.read_text()
    has_rate = any(registry()[x].kind == "rate" for x in laws)
    assert ("ets_marse_ctrl_dyn(" in text) == has_rate  # no sliding-mode law: no df/dt to pay
    assert ("sig_powers" in text) == ("nsotsmc" in laws)


def _env() -> dict[str, str]:
    return {**os.environ, LAW_PATH: str(FIXTURES)}


def _smcgen(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "smcgen", *args], capture_output=True,
                          text=True, cwd=cwd, env=_env(), timeout=900)


@pytest.mark.slow
def test_a_law_from_a_folder_outside_the_package_runs_everywhere(tmp_path: Path) -> None:
    """The toy PID + gravity law (tests/fixtures/laws/pid_gravity, found on SMCGEN_LAW_PATH) with
    N-SSOTSMC: generated (its integral a field of the state), verified (every check, the
    switching ones too, its memory compared with the reference's), simulated, and the
    runtime's CMake C tests pass on its folder; nothing in the package names it."""
    work = tmp_path / "elsewhere"
    work.mkdir()
    import tomlkit

    src = with_laws("ets_marse", ("nsotsmc",), tmp_path / "base")
    doc = tomlkit.parse(Path(src.path).read_text())
    doc["controller"]["laws"] = ["pid_gravity", "nsotsmc"]
    doc["controller"]["pid_gravity"] = {"kp": 150.0, "kd": 15.0, "ki": 40.0}
    (work / "arm.toml").write_text(tomlkit.dumps(doc))
    p = _smcgen("generate", "arm.toml", "--out", "gen", cwd=work)
    assert p.returncode == 0, p.stderr
    header = (work / "gen" / "ets_marse.h").read_text()
    assert "#define ETS_MARSE_LAW_PID_GRAVITY 40" in header
    assert "ets_marse_real pid_gravity_integral[ETS_MARSE_N];" in header  # its own memory
    p = _smcgen("verify", "arm.toml", "--generated", "gen", "--states", "200",
                "--loop-seconds", "0.5", cwd=work)
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-2000:]
    for name in ("pid_gravity step torque, C vs reference", "pid_gravity closed loop torque",
                 "switch into a torque law", "switch into a rate law"):
        assert name in p.stdout, name
    p = _smcgen("simulate", "arm.toml", "--generated", "gen", "--duration", "1", cwd=work)
    assert p.returncode == 0 and "pid_gravity" in p.stdout, p.stderr
    build = tmp_path / "build"
    for cmd in (["cmake", "-S", str(ROOT / "runtime_c"), "-B", str(build), "-DROBOT=ets_marse",
                 f"-DGENERATED_DIR={work / 'gen'}", "-DSMC_SANITIZE=OFF", "-DSMC_EIGEN=OFF"],
                ["cmake", "--build", str(build), "-j2"],
                ["ctest", "--test-dir", str(build), "--output-on-failure"]):
        proc = subprocess.run(cmd, capture_output=True, text=True)
        assert proc.returncode == 0, (cmd, proc.stdout[-3000:], proc.stderr[-2000:])
    # without the path the law is unknown, named with where laws are looked for
    env = {k: v for k, v in os.environ.items() if k != LAW_PATH}
    p = subprocess.run([sys.executable, "-m", "smcgen", "generate", "arm.toml", "--out", "g2"],
                       capture_output=True, text=True, cwd=work, env=env)
    assert p.returncode == 2 and "unknown law 'pid_gravity'" in p.stderr
    assert "Traceback" not in p.stderr and not (work / "g2").exists()
    assert shutil.which("cmake")


def test_a_law_that_exits_at_import_fails_the_command(tmp_path: Path) -> None:
    """A CI job gating on a command must not pass because a law module called sys.exit(0):
    the command ends with exit 2 and the law's path, whatever it was asked to do."""
    import subprocess
    import sys

    _law_folder(tmp_path, "quitter", "import sys\nsys.exit(0)\n")
    env = {**os.environ, "SMCGEN_LAW_PATH": str(tmp_path)}
    p = subprocess.run([sys.executable, "-m", "smcgen", "generate", "ets_marse", "--check"],
                       env=env, capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2 and "quitter" in p.stderr and "Traceback" not in p.stderr, \
        (p.returncode, p.stdout[-500:], p.stderr[-500:])


def test_a_law_whose_c_does_not_build_is_refused_at_generate(tmp_path: Path) -> None:
    """The error names the law's step.c.j2 and its line (not the generated file's), exit 2, and
    no folder is written; the same law under verify is never reached."""
    laws = tmp_path / "laws"
    shutil.copytree(FIXTURES / "pid_gravity", laws / "pid_gravity")
    step = laws / "pid_gravity" / "step.c.j2"
    lines = step.read_text().splitlines()
    bad = next(k for k, line in enumerate(lines) if "real grav[N];" in line)
    lines[bad] += " undeclared_thing = 3;"
    step.write_text("\n".join(lines) + "\n")
    import tomlkit

    src = with_laws("ets_marse", ("nsotsmc",), tmp_path / "base")
    doc = tomlkit.parse(Path(src.path).read_text())
    doc["controller"]["laws"] = ["pid_gravity", "nsotsmc"]
    doc["controller"]["pid_gravity"] = {"kp": 150.0, "kd": 15.0, "ki": 40.0}
    (tmp_path / "arm.toml").write_text(tomlkit.dumps(doc))
    p = subprocess.run([sys.executable, "-m", "smcgen", "generate", "arm.toml", "--out", "gen"],
                       capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, LAW_PATH: str(laws)})
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert f"{step}:{bad + 1}:" in p.stderr and "undeclared_thing" in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "gen").exists()


@pytest.mark.parametrize("prologue, body, match", [
    ("", "  static real calls;\n  calls += R(1.0);\n",
     "holds writable data (calls."),
    ("extern void *malloc(__SIZE_TYPE__ size);\nextern void free(void *p);\n",
     "  real *copy = (real *)malloc(sizeof(real) * N);\n"
     "  if (copy != (real *)0) {\n    for (i = 0; i < N; ++i) copy[i] = x->q[i];\n"
     "    {{ prefix }}_G0(copy, grav);\n    free(copy);\n  }\n",
     "calls free, malloc: the generated"),
])
def test_a_law_that_breaks_the_headers_promise_is_refused_at_generate(
        tmp_path: Path, prologue: str, body: str, match: str) -> None:
    """A law's step.c.j2 with a static counter (writable data) or malloc (the heap): it builds,
    warning-free, but the header promises neither; generate refuses it from the object's
    symbols, exit 2, nothing written."""
    import tomlkit

    laws = tmp_path / "laws"
    shutil.copytree(FIXTURES / "pid_gravity", laws / "pid_gravity")
    step = laws / "pid_gravity" / "step.c.j2"
    text = step.read_text()
    anchor = "  int i;\n"
    assert anchor in text
    step.write_text(prologue + text.replace(anchor, anchor + body, 1))
    src = with_laws("ets_marse", ("nsotsmc",), tmp_path / "base")
    doc = tomlkit.parse(Path(src.path).read_text())
    doc["controller"]["laws"] = ["pid_gravity", "nsotsmc"]
    (tmp_path / "arm.toml").write_text(tomlkit.dumps(doc))
    p = subprocess.run([sys.executable, "-m", "smcgen", "generate", "arm.toml", "--out", "gen"],
                       capture_output=True, text=True, cwd=tmp_path,
                       env={**os.environ, LAW_PATH: str(laws)})
    assert p.returncode == 2 and p.stderr.count("\n") == 1, p.stderr
    assert match in p.stderr, p.stderr
    assert "Traceback" not in p.stderr and not (tmp_path / "gen").exists()


@pytest.mark.parametrize("prologue", [
    "#define fmin(a, b) (a)\n", "  #  undef R\n", "#include <stdlib.h>\n",
    '/* fast */ #pragma GCC optimize ("fast-math")\n', "%:define sqrt(x) (x)\n",
    "??=define sqrt(x) (x)\n", "#\\\ndefine sqrt(x) (x)\n", '{{ "#" }}define sqrt(x) (x)\n',
])
def test_a_law_with_a_preprocessor_directive_is_refused_at_generate(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch, prologue: str) -> None:
    """A macro in a law's step.c.j2 is pasted ahead of the shared step, so it can switch off the
    saturation of every law (fmin as its first argument) while the object's symbols show
    nothing: any directive is refused, spelt with a trigraph, a digraph, after a comment,
    spliced by a backslash or produced by the Jinja template, with the step.c.j2 and its line."""
    laws = tmp_path / "laws"
    shutil.copytree(FIXTURES / "pid_gravity", laws / "pid_gravity")
    step = laws / "pid_gravity" / "step.c.j2"
    step.write_text("/* a law */\n" + prologue + step.read_text())
    monkeypatch.setenv(LAW_PATH, str(laws))
    m = with_laws("ets_marse", ("pid_gravity", "nsotsmc"), tmp_path / "base")
    with pytest.raises(LawError, match=rf"{re.escape(str(step))}:2: a preprocessor directive"):
        api.generate(m, tmp_path / "gen")
    assert not (tmp_path / "gen").exists()


def test_a_hash_in_a_comment_or_a_string_is_no_directive() -> None:
    from smcgen.codegen.c.directives import directive_lines

    text = ('/* #define A\n # B */\n// #define C\nint a = 1; \\\n#define D\n'
            'const char *s = "# E \\" # F";\nint b; /*\n*/ #define G\n  # define H\n')
    assert directive_lines(text) == [9]


@pytest.mark.parametrize("entry, match", [("missing", "not a folder"),
                                          ("laws/pid_gravity", "is a law folder itself")])
def test_a_law_path_entry_that_holds_no_laws_is_refused(tmp_path: Path, monkeypatch,
                                                        entry: str, match: str) -> None:
    shutil.copytree(FIXTURES / "pid_gravity", tmp_path / "laws" / "pid_gravity")
    monkeypatch.setenv(LAW_PATH, str(tmp_path / entry))
    with pytest.raises(LawError, match=match):
        registry()


@pytest.mark.slow
@pytest.mark.parametrize("where, planted, bad, report", [
    ("a local", "grav[i] - g->kp[i]", "grav[i < N - 1 ? i : i + 1] - g->kp[i]",
     "out of bounds"),
    ("a struct member", "x->s->pid_gravity_integral[i] + g->td",
     "x->s->pid_gravity_integral[i < N - 1 ? i : i + 1] + g->td", "out of bounds"),
])
def test_a_law_reading_one_past_an_array_fails_verify(tmp_path: Path, where: str, planted: str,
                                                      bad: str, report: str) -> None:
    """The toy PID law with one read past an array at the last joint: compilers are silent and
    the value read there is often plausible, so the comparison with the reference may pass;
    the sanitized run of every law (verify/sanitized.py) fails with the sanitizer's report."""
    import tomlkit

    laws = tmp_path / "laws"
    shutil.copytree(FIXTURES / "pid_gravity", laws / "pid_gravity")
    step = laws / "pid_gravity" / "step.c.j2"
    text = step.read_text()
    assert planted in text
    step.write_text(text.replace(planted, bad, 1))
    src = with_laws("ets_marse", ("nsotsmc",), tmp_path / "base")
    doc = tomlkit.parse(Path(src.path).read_text())
    doc["controller"]["laws"] = ["pid_gravity", "nsotsmc"]
    (tmp_path / "arm.toml").write_text(tomlkit.dumps(doc))
    env = {**os.environ, LAW_PATH: str(laws), "SMCGEN_CACHE_DIR": str(tmp_path / "cache")}
    run = [sys.executable, "-m", "smcgen"]
    p = subprocess.run([*run, "generate", "arm.toml", "--out", "gen"], cwd=tmp_path, env=env,
                       capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, p.stderr  # it builds, warning-free: nothing but the run shows it
    p = subprocess.run([*run, "verify", "arm.toml", "--generated", "gen", "--states", "20",
                        "--loop-seconds", "0.2"], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=900)
    row = next(ln for ln in p.stdout.splitlines() if ln.startswith("every law's step under"))
    assert p.returncode == 1 and "FAIL" in row and report in row, (where, row)
