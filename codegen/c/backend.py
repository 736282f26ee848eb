"""The C back end: the generated folder's C, C++ header, README and CMake project, rendered
from the kernels the generator selected (codegen/generate.py) and the model's law set.

Per kernel, CasADi's expression is printed to straight-line C (printer.py) or composed from
the kernels it calls (compose.py); the templates (templates/) lay out the header, the Eigen
wrapper, each kernel's source, the controller (one template per concern) and the build files.
"""

from __future__ import annotations

import json
import re
import textwrap
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import casadi as ca
import jinja2
import numpy as np
from smcgen.contract import APPROACH, BLEND_TIME, ESTIMATOR_GAINS, Gain
from smcgen.derive.dynamics import Dynamics
from smcgen.derive.kernels import KERNELS, of_form
from smcgen.derive.names import file_label
from smcgen.derive.robot import RobotModel
from smcgen.fileio.folder import MANIFEST, manifest_text
from smcgen.laws import Law, LawError, gains_of_set, helpers_of_set, law_set

from smcgen import __version__, contract

from ..generated import Generated, Kernel
from ..numbers import prose
from . import compose, layout
from .config import CConfig
from .directives import directive_lines
from .printer import PrintedFunction, literal, print_function
from .wrap import wrap_source, wrapped_lines

_TEMPLATES = Path(__file__).parent / "templates"
_MATH = ("SIN", "COS", "SQRT", "FABS")  # printer.py's calls, in kernel.c.j2's order
_MATH_CALL = re.compile(r"\b(" + "|".join(_MATH) + r")\(")


# The C of the kernels composed from others (KERNELS[...].form == "composed"), taking their
# callees' sources in the order KERNELS[...].calls names them.
COMPOSE: dict[str, Callable[[CConfig, list[compose.Source], int], PrintedFunction]] = {
    "dfdt": lambda cfg, src, n: compose.view(cfg, src[0], n * n, n),
    "dM0dt": lambda cfg, src, n: compose.symmetric_sum(cfg, src[0], n),
    "f": lambda cfg, src, n: compose.free_acceleration(cfg, *src, n),
}
assert set(COMPOSE) == set(of_form("composed")), "every composed kernel has its C, no other"
EIGEN_TYPES = {"matrix": "Matrix", "vector": "Vector", "poses": "Poses", "jacobian": "Jacobian",
               "matrix_vector": "Vector"}  # the Eigen wrapper's output type of each shape


def _printed(backend: CBackend, fn: ca.Function, inputs: Sequence[str],
             cfg: CConfig) -> PrintedFunction:
    # No `reciprocals` here (measured: ctrl_dyn 2.4 % faster with them), because the closed loop
    # is sensitive to the last bit of df/dt: Table 3's case 2 moved from 0.2696 to 0.2733 deg.
    return backend.printer(fn, list(inputs), cfg)  # unread inputs marked used there


def _helper_source(cfg: CConfig, symbol: str, inputs: Sequence[str], n: int, body: str) -> str:
    args = "".join(f"const {cfg.real} {a}[{cfg.macro('N')}], " for a in inputs)
    return f"static void {symbol}({args}{cfg.real} out[{n}]) {{\n{body}\n}}\n"


def _math(k: Kernel) -> tuple[str, ...]:
    """The math shorthands a kernel's source calls (SIN, COS, ...): the only ones its source
    defines, so no macro is left unused (MISRA 2.5)."""
    used = set(_MATH_CALL.findall(k.body + k.helper))
    return tuple(m for m in _MATH if m in used)


def _source(k: Kernel) -> compose.Source:
    return compose.Source(k.symbol, k.inputs, k.out_size, k.flops, k.transcendentals)


def _env(templates: Path) -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(templates)),
                              undefined=jinja2.StrictUndefined, keep_trailing_newline=True,
                              trim_blocks=False, lstrip_blocks=False)


def _c_list(values: np.ndarray, cfg: CConfig) -> str:
    return ", ".join(literal(float(v), cfg) for v in np.ravel(values))


def _check_no_directives(law: Law, fragment: str) -> None:
    """A law's C is functions only: a macro, #undef, #pragma or #include in its step.c would
    reach the shared step and every other law (codegen/c/directives.py)."""
    lines = directive_lines(fragment)
    if lines:
        text = fragment.splitlines()[lines[0] - 1].strip()
        raise LawError(f"{law.fragment_path}:{lines[0]}: a preprocessor directive "
                       f"({text[:40]!r}): a law's fragment holds C functions only, since its "
                       "macros, pragmas and includes would reach the shared step and every "
                       "other law; write a static function or a const instead")

@dataclass(frozen=True)
class CBackend:
    """The C back end as the generator sees it (the shape of SymForce's CodegenConfig): the
    printer of a CasADi function's straight-line C, the folder of its templates and the
    templates it renders (per model, per kernel, and the controller when the model has one).
    `codegen/generate.py` chooses the kernels and calls `render`; it writes no C itself."""

    name: str = "c"
    printer: Callable[[ca.Function, list[str], CConfig], PrintedFunction] = print_function
    templates: Path = _TEMPLATES
    header: str = "header.h.j2"
    wrapper: str = "eigen.hpp.j2"  # the C++ (Eigen) view of the header
    controller: str = "controller.c.j2"  # includes one template per concern
    kernel: str = "kernel.c.j2"
    readme: str = "README.md.j2"
    build: str = "CMakeLists.txt.j2"

    def render(self, model: RobotModel, selected: tuple[str, ...], profile: str,
               progress: Callable[[str], None] | None = None) -> Generated:
        """generated/<robot>/'s files for the kernels `selected` (registry order); `profile`
        is how the README's regeneration command names them."""
        return _render(self, model, selected, profile, progress)


def _render(backend: CBackend, model: RobotModel, selected: tuple[str, ...], profile: str,
            progress: Callable[[str], None] | None) -> Generated:
    step = progress or (lambda _msg: None)
    cfg = CConfig(model.name)
    kcfg = replace(cfg, local=True)  # inside kernel sources (kernel.c.j2's short names)
    n = model.n
    model_label = file_label(Path(model.path).name)
    banner = (f"/* Generated by smcgen {__version__} from {model_label} "
              f"(sha256 {model.sha256[:16]}). Do not edit. */")
    step("deriving dynamics")
    dyn = Dynamics(model)
    kernels = []
    for name, spec in KERNELS.items():
        if name not in selected:
            continue
        step(f"printing {name}")
        inputs, helper, note = spec.inputs, "", spec.note
        if spec.form == "composed":  # printed below from the kernels it calls: nothing derived
            size, printed = spec.size(n, len(model.frame_names)), PrintedFunction("", 0, 0, 0)
        elif spec.form == "column":
            fn = dyn.column_function(name)
            symbol = cfg.symbol(f"{name}_column")
            column_inputs = tuple(fn.name_in())
            column = _printed(backend, fn, column_inputs, kcfg)
            helper = _helper_source(kcfg, symbol, column_inputs, n, column.body)
            size, printed = n * n, compose.columns(kcfg, symbol, column_inputs, column, n)
            note = f"{n} calls of a one-column kernel of {column.flops} flops"
        else:
            fn = dyn.function(name)
            size, printed = fn.sparsity_out(0).numel(), _printed(backend, fn, inputs, kcfg)
        if size != spec.size(n, len(model.frame_names)):
            raise AssertionError(f"{name}: {size} outputs, the registry says "
                                 f"{spec.size(n, len(model.frame_names))}")
        kernels.append(Kernel(name=name, symbol=cfg.symbol(name), file=f"{model.name}_{name}.c",
                              doc=spec.doc, inputs=inputs, out_size=size,
                              eigen_out=EIGEN_TYPES[spec.shape],
                              body=printed.body, flops=printed.flops,
                              transcendentals=printed.transcendentals,
                              locals=printed.locals_count, helper=helper, note=note))
    by_name = {k.name: k for k in kernels}
    for i, k in enumerate(kernels):  # in registry order, so f's callees are complete
        if k.name in COMPOSE:
            built = COMPOSE[k.name](kcfg, [_source(by_name[c]) for c in KERNELS[k.name].calls], n)
            kernels[i] = by_name[k.name] = replace(
                k, body=built.body, flops=built.flops, transcendentals=built.transcendentals)
    c = model.controller
    units = sorted({j.kind for j in model.joints})
    ctx = {
        "banner": banner, "U": cfg.upper, "prefix": cfg.prefix, "real": cfg.real, "n": n,
        "title": model.title, "sha256": model.sha256, "version": __version__,
        "kernels": kernels, "model_file": _model_file(model, model_label),
        "joint_names": ", ".join(j.name for j in model.joints), "convention": model.convention,
        "gravity": [prose(g) for g in model.gravity], "has_controller": c is not None,
        "poses": list(model.frame_names), "n_links": n, "tool_frame": model.tool_frame,
        "tool_index": model.frame_names.index(model.tool_frame),
        "prismatic_joints": ", ".join(j.name for j in model.joints if j.motion.linear),
        "units": units,
        "kernel_flags": "" if profile == "all" else f" --kernels {profile}",
        "api_functions": [k.name for k in kernels]
        + (list(contract.FUNCTIONS) if c is not None else []),
    }
    if c is not None:
        ctx.update(_controller_context(model, cfg, backend.templates))
    env = _env(backend.templates)
    step("rendering templates")
    files = {
        f"{model.name}.h": env.get_template(backend.header).render(ctx),
        f"{model.name}.hpp": env.get_template(backend.wrapper).render(ctx),
    }
    readme_ctx = dict(ctx)
    if c is not None:
        files[f"{model.name}_controller.c"] = env.get_template(backend.controller).render(ctx)
        readme_ctx.update(gains={"tau_max": _plain(model.tau_max)}, gain_rows=[
            (g.name, g.unit, _plain(np.atleast_1d(c.gains[g.name])), g.interval(), g.doc)
            for g in gains_of_set(law_set(c.laws))],
            status_rows=[(name, v, doc) for name, (v, doc) in contract.STATUS.items()],
            approach_rate=_plain(np.atleast_1d(c.gains["approach_rate"])))
    # What tools read to use the folder: which model it was generated from (every command that
    # runs the code checks it), which kernels it holds, and the controller's memory.
    files[f"{model.name}_layout.json"] = json.dumps(
        {"generated": banner[3:-3], "robot": model.name, "model_sha256": model.sha256,
         "generator": __version__, "n": n,
         "kernels": {k.name: {"inputs": list(k.inputs), "out": k.out_size} for k in kernels},
         **(layout.manifest(n, law_set(c.laws)) if c is not None else {})}, indent=1) + "\n"
    files["README.md"] = env.get_template(backend.readme).render(readme_ctx)
    kernel_t = env.get_template(backend.kernel)
    for k in kernels:
        files[k.file] = kernel_t.render(ctx, k=k, math=_math(k))
    files["CMakeLists.txt"] = env.get_template(backend.build).render(
        ctx, c_files=sorted(f for f in files if f.endswith(".c")))
    law_lines = {}
    if c is not None:
        name = f"{model.name}_controller.c"
        rendered = files[name]
        files[name], origin = wrapped_lines(rendered)
        law_lines[name] = _law_lines(rendered, origin, ctx["laws"])
    files = {name: wrap_source(text) if name.endswith((".c", ".h", ".hpp"))
             and name not in law_lines else text for name, text in files.items()}
    files[MANIFEST] = manifest_text(files, model.name)
    return Generated(files=dict(sorted(files.items())), kernels=tuple(kernels),
                     law_lines=law_lines)


def _law_lines(rendered: str, origin: list[int],
               laws: list[dict]) -> dict[int, tuple[str, int]]:
    """Each line of the wrapped controller source that came from a law's step.c: (that file,
    its line). A fragment is found verbatim in the rendered text; its lines are the step.c's
    one for one where the fragment uses Jinja only within lines, as laws do."""
    spans = []
    for law in laws:
        at = rendered.find(law["fragment"])
        if at >= 0:
            spans.append((law["source"], rendered.count("\n", 0, at),
                          law["fragment"].count("\n")))
    out = {}
    for number, k in enumerate(origin, start=1):
        for source, first, count in spans:
            if first <= k < first + count:
                out[number] = (source, k - first + 1)
    return out



def _model_file(model: RobotModel, label: str) -> str:
    """How the README names the model file: models/<file> for a shipped robot, else the file's
    own name (a path would differ between machines, and generated bytes may not)."""
    from smcgen.paths import shipped_model

    shipped = shipped_model(Path(model.path).stem)
    same = shipped is not None and Path(model.path).resolve() == shipped.resolve()
    return f"models/{label}" if same else label


def _controller_context(model: RobotModel, cfg: CConfig, templates: Path) -> dict:
    c = model.controller
    assert c is not None
    laws = law_set(c.laws)
    gains = gains_of_set(laws)
    estimator = f"{cfg.upper}_ESTIMATOR_{c.estimator.upper()}"  # the header's macro
    env = _env(templates)
    names = {"prefix": cfg.prefix, "U": cfg.upper}
    local = replace(cfg, local=True)  # the controller source #defines R
    fragments = [env.from_string(law.fragment).render(names).rstrip("\n") + "\n" for law in laws]
    for law, fragment in zip(laws, fragments, strict=True):
        _check_no_directives(law, fragment)
    return {
        "helpers": helpers_of_set(laws),  # what the laws declare they call
        "td": prose(c.sample_time),
        "cutoff": prose(c.lowpass_cutoff_hz), "damping": prose(c.lowpass_damping),
        "max_missed": c.max_missed,
        "gains": {"tau_max": _c_list(model.tau_max, cfg),
                  "td": literal(c.sample_time, cfg),
                  "lowpass_hz": literal(c.lowpass_cutoff_hz, cfg),
                  "lowpass_zeta": literal(c.lowpass_damping, cfg),
                  "max_missed": c.max_missed, "estimator": estimator},
        "laws": [{"name": law.name, "upper": law.name.upper(), "code": law.code,
                  "title": law.title, "kind": law.kind, "tracks": law.tracks,
                  "memory": [m.name for m in law.memory],
                  "fragment": fragment, "source": str(law.fragment_path),
                  "joint_checks": [_range_check(g, f"g->{g.name}[i]", local)
                                   for g in _gains_read(law) if g.per_joint],
                  "scalar_checks": [_range_check(g, f"g->{g.name}", local)
                                    for g in _gains_read(law) if not g.per_joint]}
                 for law, fragment in zip(laws, fragments, strict=True)],
        "mem_size": max((len(law.memory) for law in laws), default=0),
        "has_rate": any(law.kind == "rate" for law in laws),
        "has_torque": any(law.kind == "torque" for law in laws),
        "positive": _key_bounds(0.0, False, np.inf, False, local),
        "estimator_checks": [_range_check(g, f"g->{g.name}", local) for g in ESTIMATOR_GAINS],
        "shared_scalar_checks": [_range_check(g, f"g->{g.name}", local)
                                 for g in APPROACH if not g.per_joint],
        "shared_joint_checks": [_range_check(g, f"g->{g.name}[i]", local)
                                for g in APPROACH if g.per_joint],
        "joint_defaults": [(g.name, _c_list(c.gains[g.name], cfg)) for g in gains if g.per_joint],
        "scalar_defaults": [(g.name, literal(float(c.gains[g.name]), cfg))
                            for g in gains if not g.per_joint],
        "status": [(name, f"({v})" if v < 0 else str(v), _c_comment(doc))
                   for name, (v, doc) in contract.STATUS.items()],
        "estimators": [(k, v, doc) for k, (v, doc) in contract.ESTIMATORS.items()],
        "anchors": [(k, v, doc) for k, (v, doc) in contract.ANCHORS.items()],
        "law_codes": [(law.name, law.code, law.title) for law in laws],
        "magic": f"0x{contract.MAGIC:08X}",
        "magic_busy": f"0x{contract.MAGIC_BUSY:08X}",
        "structs": [(name, [_field_line(f, cfg) for f in fields])
                    for name, fields in layout.structs(laws).items()],
    }


def _gains_read(law: Law) -> tuple[Gain, ...]:
    """The law gains a step under `law` reads: its own, and a torque law's bumpless offset."""
    return law.gains + ((BLEND_TIME,) if law.kind == "torque" else ())


def _range_check(g: Gain, lvalue: str, cfg: CConfig) -> str:
    """The C test of one gain: its range as an interval of `order_key`s (the controller's
    integer image of the reals' order), so one unsigned comparison refuses a NaN, an infinity
    and an out-of-range value alike, on the bits, with no branch and no floating-point compare."""
    low, high = _key_bounds(g.low, g.low_closed, g.high, g.high_closed, cfg)
    return f"within({lvalue}, {low}, {high})"


def _key_bounds(low: float, low_closed: bool, high: float, high_closed: bool,
                cfg: CConfig) -> tuple[str, str]:
    """The least and greatest key of the reals in the range. Consecutive keys are consecutive
    reals, so an open end is one key inside the closed one; zero has two representations, and
    R(0.0) is +0 with -0's key just below it (x >= 0 takes -0, x < 0 does not)."""
    def key(v: float) -> str:
        return f"order_key({literal(v, cfg)})"
    if low == 0.0:
        lo = key(0.0) + (" - 1U" if low_closed else " + 1U")
    else:
        lo = key(low) + ("" if low_closed else " + 1U")
    if not np.isfinite(high):
        hi = "order_key(REAL_MAX)"
    elif high == 0.0:
        hi = key(0.0) + ("" if high_closed else " - 2U")
    else:
        hi = key(high) + ("" if high_closed else " - 1U")
    return lo, hi


def _plain(values: np.ndarray) -> str:
    uniq = np.unique(values)
    return prose(uniq[0]) if uniq.size == 1 else "(" + ", ".join(map(prose, values)) + ")"


def _c_comment(text: str, width: int = 96) -> str:
    """A /* */ block wrapped to `width` columns."""
    lines = textwrap.wrap(text, width - 3, break_long_words=False, break_on_hyphens=False)
    return "/* " + "\n * ".join(lines) + " */"


def _field_line(f: layout.Field, cfg: CConfig) -> tuple[str, str]:
    decl = f.c_decl(cfg.prefix, cfg.upper)
    return decl, " " * max(1, 36 - len(decl)) + f"/* {f.doc.replace('ROBOT_', cfg.upper + '_')} */"
