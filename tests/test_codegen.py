"""Generated code: golden files, determinism, and the properties embedded integrators rely on."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from pathlib import Path

import pytest
from smcgen.codegen.generate import generate
from smcgen.fileio.folder import stale_diff, write

from .support import ROOT, model

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Werror", "-O2"]


@pytest.fixture(scope="module", params=["ets_marse", "puma560"])
def generated(request: pytest.FixtureRequest):
    return request.param, generate(model(request.param))


def test_generated_folder_is_up_to_date(generated, request: pytest.FixtureRequest) -> None:
    name, gen = generated
    folder = ROOT / "generated" / name
    if request.config.getoption("--update-golden"):
        write(gen.files, folder, name)
    diff = stale_diff(gen.files, folder)
    assert not diff, (f"generated/{name} is stale; run 'smcgen generate models/{name}.toml' or "
                      f"'pytest --update-golden'\n{diff[:20000]}")


def test_regeneration_is_byte_identical_across_processes(tmp_path: Path) -> None:
    outs = []
    for seed in ("1", "2"):
        out = tmp_path / seed
        env = dict(os.environ, PYTHONHASHSEED=seed)
        subprocess.run([sys.executable, "-m", "smcgen.cli", "generate",
                        str(ROOT / "models" / "ets_marse.toml"), "--out", str(out)],
                       check=True, env=env, capture_output=True)
        outs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert outs[0] == outs[1]
    assert outs[0] == {p.name: p.read_bytes() for p in sorted((ROOT / "generated" / "ets_marse").iterdir())}


def test_check_reports_a_stale_file_with_a_diff(tmp_path: Path) -> None:
    out = tmp_path / "gen"
    cli = [sys.executable, "-m", "smcgen.cli", "generate", str(ROOT / "models" / "ets_marse.toml"),
           "--out", str(out)]
    subprocess.run(cli, check=True, capture_output=True)
    victim = out / "ets_marse_G0.c"
    victim.write_text(victim.read_text().replace("out[1] =", "out[1] = 0 *", 1))
    proc = subprocess.run([*cli, "--check"], capture_output=True, text=True)
    assert proc.returncode == 1
    assert "ets_marse_G0.c" in proc.stdout and "-  out[1] = 0 *" in proc.stdout
    assert "stale" in proc.stderr


def test_banner_names_version_and_model_hash(generated) -> None:
    name, gen = generated
    sha = model(name).sha256[:16]
    for fname, text in gen.files.items():
        if fname.endswith((".c", ".h", ".hpp")):
            assert f"sha256 {sha}" in text.splitlines()[0] and "Do not edit" in text, fname


# The compiler's own freestanding headers (C99 4p6: every compiler provides them, with or without
# a C library; they hold macros and types, no code): the controller's bool and NULL.
FREESTANDING = ("<stdbool.h>", "<stddef.h>")


def test_only_math_h_is_included_from_the_c_library(generated) -> None:
    name, gen = generated
    for fname, text in gen.files.items():
        if fname.endswith((".c", ".h")):
            includes = re.findall(r"#include\s+(\S+)", text)
            allowed = ("<math.h>", f'"{name}.h"', *(FREESTANDING if fname.endswith(".c") else ()))
            assert all(i in allowed for i in includes), (fname, includes)


# Compiler warnings that check MISRA rules cppcheck's addon leaves out or checks less: 5.3
# (-Wshadow), 8.2 (-Wstrict-prototypes), 8.4 (-Wmissing-prototypes), 8.5 (-Wredundant-decls),
# 11.8 (-Wcast-qual), 13.2 (-Wsequence-point, in -Wall), 17.3 (-Wimplicit-function-declaration,
# an error in C99), 17.4 (-Wreturn-type, in -Wall), and the implicit conversions of 10.3/10.4
# (-Wconversion -Wdouble-promotion).
MISRA_WARNINGS = ("-Wshadow", "-Wstrict-prototypes", "-Wmissing-prototypes", "-Wredundant-decls",
                  "-Wcast-qual", "-Wconversion", "-Wdouble-promotion")


@pytest.mark.parametrize("flags", [(), ("-DSMC_USE_FLOAT",)])
def test_every_source_meets_the_misra_warnings(generated, tmp_path: Path,
                                               flags: tuple[str, ...]) -> None:
    name, _ = generated
    folder = ROOT / "generated" / name
    for src in sorted(folder.glob("*.c")):
        proc = subprocess.run(["gcc", *STRICT, *MISRA_WARNINGS, *flags, "-c", str(src), "-o",
                               str(tmp_path / "o.o"), f"-I{folder}"], capture_output=True,
                              text=True)
        assert proc.returncode == 0, f"{src.name} {flags}:\n{proc.stderr[-3000:]}"


@pytest.mark.parametrize("flags", [(), ("-DSMC_USE_FLOAT",)])
def test_every_source_builds_as_one_translation_unit(generated, tmp_path: Path,
                                                     flags: tuple[str, ...]) -> None:
    """A unity build (every source #included into one file, as some firmware builds do): no name
    is declared twice across the sources (MISRA 5.6's typedef `real` once was)."""
    name, gen = generated
    folder = ROOT / "generated" / name
    unity = tmp_path / "unity.c"
    unity.write_text("".join(f'#include "{folder / f}"\n' for f in sorted(gen.files)
                             if f.endswith(".c")))
    subprocess.run(["gcc", *STRICT, *flags, "-c", str(unity), "-o", str(tmp_path / "unity.o"),
                    f"-I{folder}"], check=True, capture_output=True, text=True)


def _objects(folder: Path, tmp_path: Path, *flags: str) -> list[Path]:
    objs = []
    for src in sorted(folder.glob("*.c")):
        obj = tmp_path / (src.stem + ("_f" if flags else "") + ".o")
        subprocess.run(["gcc", *STRICT, *flags, "-fstack-usage", "-c", str(src), "-o", str(obj),
                        f"-I{folder}"], check=True, capture_output=True)
        objs.append(obj)
    return objs


@pytest.mark.parametrize("name", ["ets_marse", "puma560"])
def test_objects_have_no_heap_no_writable_globals_and_prefixed_symbols(name: str,
                                                                      tmp_path: Path) -> None:
    objs = _objects(ROOT / "generated" / name, tmp_path)
    out = subprocess.run(["nm", *map(str, objs)], check=True, capture_output=True, text=True).stdout
    symbols = [line.split() for line in out.splitlines() if line and not line.endswith(":")]
    defined = [(kind, sym) for *_, kind, sym in symbols if kind not in "U"]
    undefined = {sym for *_, kind, sym in symbols if kind == "U"}
    assert not undefined & {"malloc", "calloc", "realloc", "free"}, undefined
    assert not [s for k, s in defined if k in "DdBbCGgSs"], "writable data in generated objects"
    exported = [s for k, s in defined if k.isupper()]
    assert exported and all(s.startswith(f"{name}_") for s in exported), exported
    assert not [s for _, s in defined if s.startswith("_") or "__" in s]


def test_float_build_is_clean_under_double_promotion(tmp_path: Path) -> None:
    _objects(ROOT / "generated" / "ets_marse", tmp_path, "-DSMC_USE_FLOAT", "-Wdouble-promotion")


def test_step_stack_is_within_4_kib(tmp_path: Path) -> None:
    _objects(ROOT / "generated" / "ets_marse", tmp_path)
    usage: dict[str, int] = {}
    for su in tmp_path.glob("*.su"):
        for line in su.read_text().splitlines():
            loc, size, kind = line.rsplit(None, 2)
            assert kind == "static", line  # no variable-length frames
            usage[loc.rsplit(":", 1)[-1]] = int(size)
    # step's frame plus the deepest thing it calls (the fused dynamics kernel or the solver).
    callees = [usage.get(k, 0) for k in ("ets_marse_ctrl_dyn", "solve_spd", "sig_powers")]
    assert usage["ets_marse_step"] + max(callees) <= 4096, usage


_CALLER = """#include "{robot}.h"
int main(void) {{
  {robot}_gains g;
  {robot}_state s;
  {robot}_real q[{upper}_N] = {{0}};
  {robot}_default_gains(&g);
  return {robot}_init(&s, &g, q) < 0;
}}
"""


@pytest.mark.parametrize("precision", ["double", "float"])
def test_the_generated_folder_is_a_cmake_subdirectory(tmp_path: Path, precision: str) -> None:
    """An integrator's project: add_subdirectory(<generated folder>), link the robot's target."""
    robot = "puma560"
    target = robot if precision == "double" else f"{robot}_float"
    assert _firmware(tmp_path, ROOT / "generated" / robot, robot, target) == 0


def _firmware(tmp_path: Path, folder: Path, robot: str, target: str) -> int:
    """Build and run a firmware project that add_subdirectory()s `folder`; its exit code."""
    tmp_path.mkdir(parents=True, exist_ok=True)
    (tmp_path / "main.c").write_text(_CALLER.format(robot=robot, upper=robot.upper()))
    (tmp_path / "CMakeLists.txt").write_text(
        "cmake_minimum_required(VERSION 3.16)\nproject(firmware C)\n"
        f'add_subdirectory("{folder}" generated)\n'
        f"add_executable(firmware main.c)\ntarget_link_libraries(firmware PRIVATE {target})\n")
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(tmp_path), "-B", str(build)], check=True,
                   capture_output=True)
    subprocess.run(["cmake", "--build", str(build), "-j2"], check=True, capture_output=True)
    return subprocess.run([str(build / "firmware")]).returncode


def test_float_objects_do_not_link_with_a_double_caller(tmp_path: Path) -> None:
    """The ABI guard: a caller compiled for double and objects built for float (or the other
    way round) fail at link time instead of passing doubles where floats are read."""
    robot = "puma560"
    folder = ROOT / "generated" / robot
    main = tmp_path / "main.c"
    main.write_text(_CALLER.format(robot=robot, upper=robot.upper()))
    objects = {}
    for precision, flags in (("double", []), ("float", ["-DSMC_USE_FLOAT"])):
        out = tmp_path / precision
        out.mkdir()
        objects[precision] = _objects(folder, out, *flags)
    for caller, flags in (("double", []), ("float", ["-DSMC_USE_FLOAT"])):
        for lib in ("double", "float"):
            proc = subprocess.run(["gcc", "-std=c99", *flags, f"-I{folder}", str(main),
                                   *map(str, objects[lib]), "-lm", "-o", str(tmp_path / "a.out")],
                                  capture_output=True, text=True)
            assert (proc.returncode == 0) == (caller == lib), (caller, lib, proc.stderr[-500:])
            if caller != lib:
                assert "undefined reference" in proc.stderr


def test_the_controller_profile_is_what_firmware_links(tmp_path: Path) -> None:
    """`generate --kernels controller`: only the kernels the controller calls, within the
    size target, and still a complete CMake subdirectory an integrator links and runs."""
    import time

    from smcgen.bindings.toolchain import compile_objects

    from .support import FIGURES, with_laws

    robot = "ets_marse"
    # The kernels are what the law set calls: the sliding-mode laws G0 and ctrl_dyn, computed
    # torque M0 and C0qd besides; the size target holds for the paper's two laws.
    for laws, expected in ((("nsotsmc", "sosmc"), ("G0", "controller", "ctrl_dyn")),
                           (("computed_torque",), ("C0qd", "G0", "M0", "controller")),
                           (("teach",), ("G0", "controller"))):
        gen = generate(with_laws(robot, laws, tmp_path / "laws"), kernels="controller")
        kernels = sorted(f for f in gen.files if f.startswith(f"{robot}_") and f.endswith(".c"))
        assert kernels == [f"{robot}_{k}.c" for k in expected], laws
        c_bytes = sum(len(t.encode()) for f, t in gen.files.items() if f.endswith((".c", ".h")))
        FIGURES.append(f"controller profile {robot} [{', '.join(laws)}]: C {c_bytes / 1024:.1f} "
                       "KiB")
        if laws == ("nsotsmc", "sosmc"):
            assert c_bytes <= 80 * 1024  # issue 15's target for the controller profile
    gen = generate(model(robot), kernels="controller")
    kernels = sorted(f for f in gen.files if f.startswith(f"{robot}_") and f.endswith(".c"))
    assert kernels == [f"{robot}_{k}.c" for k in ("C0qd", "G0", "M0", "controller", "ctrl_dyn")]
    c_bytes = sum(len(t.encode()) for f, t in gen.files.items() if f.endswith((".c", ".h")))
    assert "--kernels controller" in gen.files["README.md"]
    folder = tmp_path / robot
    write(gen.files, folder, robot)
    t0 = time.perf_counter()
    compile_objects(robot, tmp_path / "objects", generated=folder)
    FIGURES.append(f"controller profile {robot}: C {c_bytes / 1024:.1f} KiB (folder "
                   f"{gen.total_bytes / 1024:.1f} KiB), serial -O2 compile "
                   f"{time.perf_counter() - t0:.2f} s")
    assert _firmware(tmp_path / "project", folder, robot, robot) == 0
    # and --check compares against the same profile
    assert stale_diff(generate(model(robot), kernels="controller").files, folder) == ""
    assert stale_diff(gen.files, ROOT / "generated" / robot) != ""


def test_a_kernel_list_adds_what_the_controller_needs_and_refuses_unknown_names() -> None:
    from smcgen.codegen.generate import select_kernels
    from smcgen.derive.errors import ModelError

    m = model("puma560")
    assert m.controller.laws == ("nsotsmc", "sosmc")  # the default set: G0 and ctrl_dyn
    assert select_kernels(m, "fk") == ("G0", "fk", "ctrl_dyn")
    assert select_kernels(m, "dfdt") == ("G0", "dfdt", "ctrl_dyn")
    # a composed kernel brings what it calls
    assert select_kernels(m, "f") == ("M0", "G0", "C0qd", "f", "ctrl_dyn")
    assert select_kernels(m, "dM0dt") == ("C0", "G0", "dM0dt", "ctrl_dyn")
    assert len(select_kernels(m, "all")) == 12
    for bad in ("fk,nope", "", " , "):
        with pytest.raises(ModelError, match="--kernels"):
            select_kernels(m, bad)
    p = subprocess.run([sys.executable, "-m", "smcgen", "generate", "puma560", "--kernels",
                        "mass_matrix", "--check"], capture_output=True, text=True, cwd=ROOT)
    assert p.returncode == 2 and "unknown kernel mass_matrix" in p.stderr


def test_every_controller_template_is_included_once() -> None:
    """controller.c.j2 is the list of its concerns: a part left out (or included twice) would
    drop (or repeat) C, which only the golden files of the models that exercise it would see."""
    templates = ROOT / "codegen" / "c" / "templates"
    included = re.findall(r'include "(controller_[a-z]+\.c\.j2)"',
                          (templates / "controller.c.j2").read_text())
    parts = sorted(p.name for p in templates.glob("controller_*.c.j2"))
    assert sorted(included) == parts and len(set(included)) == len(included), included


@pytest.mark.parametrize("name", ["ets_marse", "puma560", "stanford"])
def test_generated_lines_are_wrapped_as_c_reads_them(name: str) -> None:
    """Every line within 100 columns; a block comment's continuation keeps its ' * ' column
    (before: ets_marse.h's comments lost it); no line ends in a type qualifier (a declaration
    broken after 'const'). A comment after code continues under its text, without a star."""
    from smcgen.codegen.c.wrap import _STICKY

    for path in sorted((ROOT / "generated" / name).glob("*.[ch]*")):
        in_comment = False
        lines = path.read_text().splitlines()
        for i, line in enumerate(lines):
            where = f"{path.name}:{i + 1}: {line}"
            assert len(line) <= 100 or line.lstrip().startswith("#"), where
            stripped = line.strip()
            if in_comment:
                assert stripped.startswith("*") or not stripped, where
            code = re.sub(r"/\*.*?(\*/|$)", "", line)
            if code.strip() and not in_comment:
                assert code.split()[-1] not in _STICKY, where
            opened, closed = line.rfind("/*"), line.rfind("*/")
            block = stripped.startswith("/*") or in_comment  # not a comment after code
            in_comment = block and (opened > closed or (in_comment and closed < 0))
