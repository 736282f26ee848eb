"""A robot's simulation scenario, read from data: `scenarios/<robot>.toml` beside the model file.

A scenario holds what the closed loop needs besides the model: the true world (model errors,
friction scale, encoder, disturbance, the bodies fixed to the links: a wearer's segments or a
payload), the exercise, the cases the comparison runs (the paper's two subjects for
ETS-MARSE) and the fault list. A robot without a scenario file gets `generic_scenario`: a
two-joint exercise about mid-range and a 1 kg payload, so any model can be simulated, and the
file (see models/scenarios/ets_marse.toml) is where a user makes it their own. Strings are parsed
by the model file's whitelisted arithmetic, never evaluated.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import sympy as sp
from smcgen.contract import ERR_NONFINITE, STATUS
from smcgen.derive.bounds import check_samples
from smcgen.derive.errors import ModelError
from smcgen.derive.robot import RobotModel
from smcgen.derive.tables import TableReader, read_toml
from smcgen.laws import registry

from .actuators import MAX_DELAY, ActuatorSpec, CurrentLoop, Elasticity, Ripple
from .exercise import DEG, Exercise

FORMAT_VERSION = 1
SEGMENTS = ("upper_arm", "forearm", "hand")
AXES = ("x", "y", "z")
FAULT_KINDS = ("nan", "stuck", "jitter", "hold", "push")
MAX_DISTURBANCE_TERMS = 8  # SMC_SIM_MAX_TERMS of the native loop


@dataclass(frozen=True)
class Segment:
    """A wearer's segment fixed to a link: long axis `axis` (0, 1, 2) from `proximal`."""

    segment: str
    link: int
    axis: int
    proximal: np.ndarray


@dataclass(frozen=True)
class Payload:
    link: int
    mass: float  # kg, times the case's payload_scale
    com: np.ndarray  # link frame
    inertia: np.ndarray  # principal moments about the COM, link axes


@dataclass(frozen=True)
class Case:
    number: int
    note: str
    wearer_mass: float | None = None  # kg
    wearer_height: float | None = None  # m
    payload_scale: float = 1.0


@dataclass(frozen=True)
class WorldSpec:
    mass_error: np.ndarray  # per link, fraction
    com_error: np.ndarray
    armature_error: np.ndarray
    coulomb_smoothing: float  # rad/s
    substeps: int
    encoder_counts: float  # per motor revolution
    encoder_noise_counts: float
    gear_ratio: np.ndarray
    dis_amplitude: np.ndarray  # N m (N) at reference_mass
    dis_reference_mass: float
    dis_frequency: np.ndarray  # (K,) Hz
    dis_weight: np.ndarray  # (K,)
    dis_phase: np.ndarray  # (K, n) rad
    wearer: tuple[Segment, ...] = ()
    payloads: tuple[Payload, ...] = ()
    friction_scale: float = 1.0  # a campaign's draw; 1 in a scenario file
    # what the true robot has beyond the model's (an imported URDF has no armature or friction):
    # per joint, kg m^2 (kg) and N m s/rad, N m (N s/m, N); None: nothing
    armature_added: np.ndarray | None = None
    viscous_added: np.ndarray | None = None
    coulomb_added: np.ndarray | None = None
    actuators: ActuatorSpec | None = None  # None: ideal rigid drives (simulate/actuators.py)


@dataclass(frozen=True)
class FaultCase:
    name: str
    description: str
    kind: str
    joints: tuple[int, ...] = ()
    samples: int = 0
    seconds: float = 0.0
    jitter: float = 0.0
    stiffness: float = 0.0
    damping: float = 0.0
    torque: float = 0.0
    expect_status: int | None = None


@dataclass(frozen=True)
class FaultPlan:
    case: int
    start: float
    duration: float
    cases: tuple[FaultCase, ...]


@dataclass(frozen=True)
class Population:
    """What a campaign draws from (simulate/population.py says how)."""

    height: tuple[float, float, float, float] = (1.75, 0.07, 1.55, 1.95)  # mean, sd, lo, hi
    bmi: tuple[float, float, float, float] = (25.0, 3.5, 18.5, 35.0)
    mass_error: float = 0.30  # half-width
    com_error: float = 0.30
    armature_error: float = 0.15
    friction: tuple[float, float] = (0.5, 1.5)
    disturbance: tuple[float, float] = (0.5, 1.5)
    encoder_noise: tuple[float, float] = (0.0, 0.5)  # counts
    payload_scale: tuple[float, float] = (0.5, 2.5)
    # drawn only in a campaign with --actuators: scales of the springs and of the current
    # loop's bandwidth, and the delay in whole samples
    stiffness: tuple[float, float] = (0.7, 1.3)
    bandwidth: tuple[float, float] = (0.5, 2.0)
    delay: tuple[float, float] = (0.0, 2.0)


# The physical domain of each drawn range's lower end: a negative height or friction scale is
# no wearer or drive (and reached Pinocchio as a negative mass).
_POPULATION_FLOOR = {"height": (0.5, "m: an adult wearer"), "bmi": (10.0, "kg/m^2"),
                     "friction": (0.0, "a scale of the model's friction"),
                     "disturbance": (0.0, "a scale of the scenario's disturbance"),
                     "encoder_noise": (0.0, "counts"), "payload_scale": (0.0, "a scale"),
                     "stiffness": (0.05, "a scale of the springs"),
                     "bandwidth": (0.01, "a scale of the current loop's bandwidth"),
                     "delay": (0.0, "whole samples")}


def _population(r: TableReader) -> Population:
    """The scenario's `[campaign]` table over the defaults (fields as in `Population`)."""
    values: dict[str, Any] = {}
    names: dict = {}
    for f in dataclasses.fields(Population):
        if not r.has(f.name):
            continue
        default = getattr(Population(), f.name)
        if isinstance(default, tuple):
            v = tuple(float(x) for x in r.vector(f.name, names, len(default)))
            lo, hi = v[-2], v[-1]
            if not lo <= hi or (len(v) == 4 and (v[1] < 0 or not lo <= v[0] <= hi)):
                raise r.fail(f.name, "expected lo <= hi (and sd >= 0, lo <= mean <= hi)")
            floor, unit = _POPULATION_FLOOR[f.name]
            if lo < floor:
                raise r.fail(f.name, f"the range starts at {lo:g}, below {floor:g} ({unit})")
            if f.name == "delay" and (lo != int(lo) or hi != int(hi) or hi > MAX_DELAY):
                raise r.fail(f.name, f"whole samples from 0 to {MAX_DELAY}")
        else:
            v = r.real(f.name, names, nonneg=True)
            if v >= 1:
                raise r.fail(f.name, "a relative error's half-width must be below 1")
        values[f.name] = v
    r.done()
    return Population(**values)


@dataclass(frozen=True)
class TeachSpec:
    """The therapist's hand holding `frame` through a spring-damper grip, moving as the exercise
    moves that point; the stiff hold it is compared against is computed torque at `hold_wn`."""

    frame: str
    stiffness: float  # N/m
    damping: float  # N s/m
    hold_wn: float  # rad/s


@dataclass(frozen=True)
class Scenario:
    path: str  # "" for the generic scenario
    world: WorldSpec
    exercise: Exercise
    cases: tuple[Case, ...]
    faults: FaultPlan | None
    # published figures to print beside: (case, controller) -> (rms error deg, rms torque N m)
    reference: dict[tuple[int, str], tuple[float, float]] = field(default_factory=dict)
    reference_source: str = ""
    population: Population = field(default_factory=lambda: Population())
    teach: TeachSpec | None = None  # the teach scenario ([teach]), where the file has one
    # the drives the file describes ([actuators]); the world has them only when asked
    actuators: ActuatorSpec | None = None

    def digest(self) -> str:
        """SHA-256 of what the scenario holds (every field, numbers in shortest round-trip
        form): what identifies the generic scenario, which has no file to hash."""
        import dataclasses
        import hashlib
        import json

        def plain(x: Any) -> Any:
            if isinstance(x, np.ndarray):
                return x.tolist()
            if isinstance(x, np.generic):
                return x.item()
            raise TypeError(type(x).__name__)

        fields = dataclasses.asdict(self)
        fields["reference"] = sorted(map(list, self.reference.items()))
        text = json.dumps(fields, default=plain, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()

    def actuated(self, elements: tuple[str, ...] | None = None) -> Scenario:
        """This scenario in a world with its drives (all elements, or only `elements`)."""
        if self.actuators is None:
            raise ModelError(self.path or "(generic scenario)", "actuators",
                             "the scenario describes no drives (an [actuators] table)")
        spec = self.actuators if elements is None else self.actuators.only(elements)
        return dataclasses.replace(self, world=dataclasses.replace(self.world, actuators=spec))

    def case_label(self, number: int) -> str:
        """What a case is, in file names and headings: 'subject 1' for a wearer (the paper's
        subjects), 'case 1' otherwise (a payload)."""
        case = next((c for c in self.cases if c.number == number), None)
        return f"subject {number}" if case is not None and case.wearer_mass else f"case {number}"

    def case(self, number: int) -> Case:
        for c in self.cases:
            if c.number == number:
                return c
        known = ", ".join(str(c.number) for c in self.cases)
        raise ModelError(self.path or "(generic scenario)", "cases",
                         f"no case {number} (cases: {known})")


def scenario_path(model: RobotModel) -> Path:
    """`scenarios/<model file's name>` in the model file's folder: a folder of its own, so that
    every `*.toml` beside the models is a model."""
    p = Path(model.path)
    return p.parent / "scenarios" / p.name


def load_scenario(model: RobotModel, path: str | Path | None = None) -> Scenario:
    """The scenario of `model`: `path`, else the file beside the model, else the generic one."""
    if path is None:
        candidate = scenario_path(model)
        if not candidate.is_file():
            return generic_scenario(model)
        path = candidate
    return _read(model, str(path))


def _names(model: RobotModel) -> dict[str, sp.Expr]:
    # The model's constants as the doubles the model holds (rationals of them: exact).
    return {"pi": sp.pi, **{k: sp.Rational(repr(v)) for k, v in model.constants.items()}}


def _joint_index(r: TableReader, key: str, model: RobotModel, value: object) -> int:
    names = [j.name for j in model.joints]
    if value not in names:
        raise r.fail(key, f"'{value}' is not a joint of {model.name} ({', '.join(names)})")
    return names.index(value)  # type: ignore[arg-type]


def _link_index(r: TableReader, key: str, model: RobotModel) -> int:
    value = r.text(key)
    names = [lk.name for lk in model.links]
    if value not in names:
        raise r.fail(key, f"'{value}' is not a link of {model.name} ({', '.join(names)})")
    return names.index(value)


def _floats(r: TableReader, key: str, names: dict, size: int, default: object = ...) -> np.ndarray:
    return np.array([float(v) for v in r.vector(key, names, size, default=default)])


def _int(r: TableReader, key: str, low: int, high: int, default: object = ...) -> int:
    value = r.raw(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
        raise r.fail(key, f"expected an integer in [{low}, {high}], got {value!r}")
    return value


def _read(model: RobotModel, file: str) -> Scenario:
    top = TableReader(file, read_toml(file), "")
    fmt = top.raw("format")
    if fmt != FORMAT_VERSION:
        raise top.fail("format", f"unsupported format {fmt!r} (this smcgen reads "
                       f"{FORMAT_VERSION})")
    robot = top.text("robot")
    if robot != model.name:
        raise top.fail("robot", f"the scenario is for '{robot}', the model is '{model.name}'")
    names = _names(model)
    exercise = _exercise(top.sub("exercise"), model, names)
    world = _world(top.sub("world"), model, names)
    cases = tuple(_case(c, names) for c in top.items("cases"))
    numbers = [c.number for c in cases]
    if len(set(numbers)) != len(numbers):
        raise top.fail("cases", "two cases have the same number")
    if world.wearer and any(c.wearer_mass is None for c in cases):
        raise top.fail("cases", "the world has a wearer: every case needs wearer = {mass, height}")
    faults = _faults(top.sub("faults"), model, names, numbers) if top.has("faults") else None
    reference: dict[tuple[int, str], tuple[float, float]] = {}
    source = ""
    if top.has("reference"):
        ref = top.sub("reference")
        source = ref.text("source")
        for row in ref.items("figures"):
            case = _int(row, "case", 0, 10**6)
            if case not in numbers:
                raise row.fail("case", f"no case {case}")
            law = row.text("controller", tuple(registry()))
            reference[(case, law)] = (row.real("rms_error_deg", names, nonneg=True),
                                      row.real("rms_torque_nm", names, nonneg=True))
            row.done()
        ref.done()
    population = _population(top.sub("campaign")) if top.has("campaign") else Population()
    teach = _teach(top.sub("teach"), model, names) if top.has("teach") else None
    actuators = (_actuators(top.sub("actuators"), model, names) if top.has("actuators")
                 else None)
    top.done()
    return Scenario(path=file, world=world, exercise=exercise, cases=cases, faults=faults,
                    reference=reference, reference_source=source, population=population,
                    teach=teach, actuators=actuators)


def _actuators(r: TableReader, model: RobotModel, names: dict) -> ActuatorSpec:
    """The `[actuators]` table: each element a sub-table with its `source` (or, for the
    encoder and the delay, the table's own `source`)."""
    n = model.n
    r.text("source")
    encoder = r.text("encoder", ("link", "motor"), default="link")
    delay = _int(r, "delay_samples", 0, MAX_DELAY, default=0)
    elasticity = current = ripple = None
    if r.has("elasticity"):
        e = r.sub("elasticity")
        e.text("source")
        t1, t2 = e.per_joint("t1", names, n), e.per_joint("t2", names, n)
        if np.any(t2 <= t1):
            raise e.fail("t2", "each T2 must exceed its T1 (the catalogue's segments)")
        elasticity = Elasticity(t1=t1, t2=t2, k1=e.per_joint("k1", names, n),
                                k2=e.per_joint("k2", names, n), k3=e.per_joint("k3", names, n),
                                damping=e.per_joint("damping", names, n, positive=False),
                                backlash=(e.per_joint("backlash", names, n, positive=False)
                                          if e.has("backlash") else None))
        for key in ("damping", "backlash"):
            value = getattr(elasticity, key)
            if value is not None and np.any(value < 0):
                raise e.fail(key, "every value must be non-negative")
        e.done()
        if np.any(model.armature <= 0):
            i = int(np.argmin(model.armature > 0))
            raise ModelError(model.path, f"joints[{i}].armature", f"{e.file} asks for elastic "
                             f"drives ([actuators.elasticity]), which carry the rotor's inertia "
                             f"on the motor side: joint '{model.joints[i].name}' has none")
    if r.has("current_loop"):
        c = r.sub("current_loop")
        c.text("source")
        current = CurrentLoop(bandwidth_hz=c.per_joint("bandwidth_hz", names, n),
                              limit=c.per_joint("limit", names, n))
        c.done()
    if r.has("ripple"):
        p = r.sub("ripple")
        p.text("source")
        ripple = Ripple(amplitude=p.per_joint("amplitude", names, n, positive=False),
                        per_revolution=p.per_joint("per_revolution", names, n, positive=False),
                        cogging=p.per_joint("cogging", names, n, positive=False),
                        cogging_per_revolution=p.per_joint("cogging_per_revolution", names, n,
                                                           positive=False))
        for key in ("amplitude", "per_revolution", "cogging", "cogging_per_revolution"):
            if np.any(getattr(ripple, key) < 0):
                raise p.fail(key, "every value must be non-negative")
        if np.any(ripple.amplitude >= 1):
            raise p.fail("amplitude", "a ripple of 100 % or more reverses the torque")
        p.done()
    r.done()
    return ActuatorSpec(elasticity=elasticity, motor_encoder=encoder == "motor",
                        current_loop=current, ripple=ripple, delay_samples=delay)


def _teach(r: TableReader, model: RobotModel, names: dict) -> TeachSpec:
    frame = r.text("frame", model.frame_names)
    spec = TeachSpec(frame=frame, stiffness=r.real("stiffness", names, positive=True),
                     damping=r.real("damping", names, nonneg=True),
                     hold_wn=r.real("hold_wn", names, positive=True))
    r.text("source")
    r.done()
    return spec


def _exercise(r: TableReader, model: RobotModel, names: dict) -> Exercise:
    n = model.n
    unit = r.text("angle_unit", ("deg", "rad"))
    scale = DEG if unit == "deg" else 1.0
    start = _floats(r, "start", names, n) * scale
    moves = r.items("moves")
    joints, amps, labels = [], [], []
    for m in moves:
        j = _joint_index(m, "joint", model, m.raw("joint"))
        if j in joints:
            raise m.fail("joint", "moved twice")
        joints.append(j)
        amps.append(m.real("amplitude", names) * scale)
        labels.append(m.text("label", default=model.joints[j].name))
        m.done()
    stroke = r.real("stroke", names, positive=True)
    reps = _int(r, "repetitions", 1, 1000)
    rest = r.real("rest", names, nonneg=True)
    r.done()
    for j, a in zip(joints, amps, strict=True):
        lo, hi = sorted((start[j], start[j] + a))
        if lo < model.q_min[j] - 1e-12 or hi > model.q_max[j] + 1e-12:
            raise ModelError(r.file, "exercise.moves", f"joint '{model.joints[j].name}' would "
                             "leave its position limits")
    exercise = Exercise(start=start, joints=tuple(joints), labels=tuple(labels),
                        amplitude=np.array(amps), stroke=stroke, repetitions=reps, rest=rest)
    if model.controller is not None:  # rest and stroke bound the run's length
        check_samples(r.file, "exercise", exercise.duration, model.controller.sample_time)
    return exercise


def _world(r: TableReader, model: RobotModel, names: dict) -> WorldSpec:
    n = model.n
    d = r.sub("disturbance")
    freq = np.array([float(v) for v in d.vector("frequency", names, len(d.raw("frequency")))])
    k = freq.size
    if not 1 <= k <= MAX_DISTURBANCE_TERMS:
        raise d.fail("frequency", f"between 1 and {MAX_DISTURBANCE_TERMS} sinusoids "
                     "(runtime_c/sim/smc_sim.h)")
    weight = _floats(d, "weight", names, k)
    phase_rows = d.raw("phase")
    if not isinstance(phase_rows, list) or len(phase_rows) != k:
        raise d.fail("phase", f"expected {k} rows of {n} phases (one per frequency)")
    phase = np.array([[float(v) for v in TableReader(d.file, {"row": row}, d.field("phase"))
                       .vector("row", names, n)] for row in phase_rows])
    spec = WorldSpec(
        mass_error=_floats(r, "mass_error", names, n),
        com_error=_floats(r, "com_error", names, n),
        armature_error=_floats(r, "armature_error", names, n),
        coulomb_smoothing=r.real("coulomb_smoothing", names, positive=True),
        substeps=_int(r, "substeps", 1, 1000, default=10),
        encoder_counts=r.real("encoder_counts", names, positive=True),
        encoder_noise_counts=r.real("encoder_noise_counts", names, nonneg=True),
        gear_ratio=_floats(r, "gear_ratio", names, n),
        dis_amplitude=_floats(d, "amplitude", names, n),
        dis_reference_mass=d.real("reference_mass", names, positive=True, default=1),
        dis_frequency=freq, dis_weight=weight, dis_phase=phase,
        wearer=tuple(_segment(s, model, names) for s in r.items("wearer"))
        if r.has("wearer") else (),
        payloads=tuple(_payload(p, model, names) for p in r.items("payloads"))
        if r.has("payloads") else (),
        **{key: _floats(r, key, names, n) for key in _ADDED if r.has(key)},
    )
    d.done()
    r.done()
    base = {"armature_added": model.armature, "viscous_added": model.viscous,
            "coulomb_added": model.coulomb}
    for key in _ADDED:
        added = getattr(spec, key)
        if added is not None and not np.all(base[key] + added >= 0):
            raise r.fail(key, f"the model's {key.split('_')[0]} plus this must be >= 0 at "
                         "every joint")
    for key in ("mass_error", "com_error", "armature_error"):
        if np.any(getattr(spec, key) <= -1):
            raise r.fail(key, "an error of -100 % or less leaves no body")
    if np.any(spec.gear_ratio <= 0):
        raise r.fail("gear_ratio", "every ratio must be positive")
    return spec


_ADDED = ("armature_added", "viscous_added", "coulomb_added")


def _segment(r: TableReader, model: RobotModel, names: dict) -> Segment:
    out = Segment(segment=r.text("segment", SEGMENTS), link=_link_index(r, "link", model),
                  axis=AXES.index(r.text("axis", AXES)),
                  proximal=_floats(r, "proximal", names, 3))
    r.done()
    return out


def _payload(r: TableReader, model: RobotModel, names: dict) -> Payload:
    out = Payload(link=_link_index(r, "link", model), mass=r.real("mass", names, positive=True),
                  com=_floats(r, "com", names, 3, default=[0, 0, 0]),
                  inertia=_floats(r, "inertia", names, 3))
    r.done()
    if np.any(out.inertia <= 0):
        raise r.fail("inertia", "principal moments must be positive")
    return out


def _case(r: TableReader, names: dict) -> Case:
    number = _int(r, "number", 0, 10**6)
    note = r.text("note")
    mass = height = None
    if r.has("wearer"):
        w = r.sub("wearer")
        mass, height = w.real("mass", names, positive=True), w.real("height", names, positive=True)
        w.done()
    scale = r.real("payload_scale", names, default=1, nonneg=True)
    r.done()
    return Case(number=number, note=note, wearer_mass=mass, wearer_height=height,
                payload_scale=scale)


def _faults(r: TableReader, model: RobotModel, names: dict, numbers: list[int]) -> FaultPlan:
    case = _int(r, "case", 0, 10**6)
    if case not in numbers:
        raise r.fail("case", f"no case {case}")
    start = r.real("start", names, positive=True)
    duration = r.real("duration", names, positive=True)
    if model.controller is not None:
        check_samples(r.file, r.field("duration"), duration, model.controller.sample_time)
    out = []
    for f in r.items("cases"):
        kind = f.text("kind", FAULT_KINDS)
        joints = f.raw("joints", [])
        if not isinstance(joints, list):
            raise f.fail("joints", "expected an array of joint names")
        status = f.text("expect_status", tuple(STATUS)) if f.has("expect_status") else None
        out.append(FaultCase(
            name=f.text("name"), description=f.text("description"), kind=kind,
            joints=tuple(_joint_index(f, "joints", model, j) for j in joints),
            samples=_int(f, "samples", 1, 10**6, default=1) if kind in ("nan", "stuck") else 0,
            seconds=f.real("seconds", names, positive=True) if kind in ("hold", "push") else 0.0,
            jitter=f.real("jitter", names, positive=True) if kind == "jitter" else 0.0,
            stiffness=f.real("stiffness", names, nonneg=True) if kind == "hold" else 0.0,
            damping=f.real("damping", names, nonneg=True) if kind == "hold" else 0.0,
            torque=f.real("torque", names) if kind == "push" else 0.0,
            expect_status=STATUS[status][0] if status else None))
        if kind in ("nan", "hold", "push") and not out[-1].joints:
            raise f.fail("joints", f"a '{kind}' fault needs at least one joint")
        f.done()
    r.done()
    if start >= duration:
        raise r.fail("start", "the fault must start before the run ends")
    td = model.controller.sample_time if model.controller is not None else 0.0
    recovery = 2.0  # s after the fault that simulate/faults.py judges the recovery on
    for i, f in enumerate(out):
        length = f.samples * td + f.seconds
        if start + length + recovery > duration:
            raise ModelError(r.file, f"faults.cases[{i}]", f"'{f.name}' lasts {length:g} s from "
                             f"{start:g} s: with the {recovery:g} s of recovery it judges, longer "
                             f"than the run's {duration:g} s")
    return FaultPlan(case=case, start=start, duration=duration, cases=tuple(out))


# Today's generic choices for a robot without a scenario file (estimates, as the file's are).
_PATTERN = {"mass_error": (0.25, -0.20, 0.30, -0.25, 0.20, -0.30, 0.25, -0.20),
            "com_error": (-0.20, 0.25, -0.30, 0.20, -0.25, 0.30, -0.20, 0.25),
            "armature_error": (0.10, -0.10, 0.15, -0.15, 0.10, -0.10, 0.15, -0.15)}


def generic_scenario(model: RobotModel) -> Scenario:
    """Two revolute joints after the first about mid-range (errors are in degrees: a prismatic
    joint is held), 30 deg or 40 % of their span; a 1 kg payload (cases 1 and 2: 1 and 1.17 kg)
    on the last link; 100:1 drives; disturbance 0.4 N m per joint."""
    n = model.n
    mid, span = 0.5 * (model.q_min + model.q_max), model.q_max - model.q_min
    revolute = [i for i, j in enumerate(model.joints) if not j.motion.linear] or [0]
    joints = tuple(revolute[1:3]) if len(revolute) > 2 else (revolute[0],)
    amp = np.array([min(30 * DEG, 0.4 * span[j]) for j in joints])
    start = mid.copy()
    for j, a in zip(joints, amp, strict=True):
        start[j] = mid[j] - a / 2
    exercise = Exercise(start=start, joints=joints,
                        labels=tuple(f"joint {j + 1}" for j in joints), amplitude=amp,
                        stroke=3.0, repetitions=2, rest=0.5)
    phase = np.linspace(0.3, 2.9, n)
    world = WorldSpec(
        **{k: np.array([v[i % len(v)] for i in range(n)]) for k, v in _PATTERN.items()},
        coulomb_smoothing=0.01, substeps=10, encoder_counts=2000, encoder_noise_counts=0.25,
        gear_ratio=np.full(n, 100.0), dis_amplitude=np.full(n, 0.4), dis_reference_mass=1.0,
        dis_frequency=np.array([0.35, 1.3]), dis_weight=np.array([0.6, 0.4]),
        dis_phase=np.array([phase, phase[::-1] * 1.7]),
        payloads=(Payload(link=n - 1, mass=1.0, com=np.zeros(3), inertia=np.full(3, 1e-3)),))
    cases = (Case(1, "generic: 1 kg payload on the last link"),
             Case(2, "generic: 1.17 kg payload on the last link", payload_scale=88.0 / 75.0))
    return Scenario(path="", world=world, exercise=exercise, cases=cases,
                    faults=_generic_faults(model, joints))


def _generic_faults(model: RobotModel, joints: tuple[int, ...]) -> FaultPlan:
    """The sensor and timing faults of ETS-MARSE's scenario on the exercised joints, and a push
    of 10 % of the drive limit: what any robot's controller must survive."""
    j = joints[-1]
    push = 0.1 * float(model.tau_max[j])
    return FaultPlan(case=1, start=2.0, duration=6.0, cases=(
        FaultCase("sample lost (NaN)", "one sample of the exercised joint is NaN", "nan", (j,),
                  samples=1, expect_status=ERR_NONFINITE),
        FaultCase("dropout burst", "the joint's encoder gives NaN for 20 samples", "nan", (j,),
                  samples=20, expect_status=ERR_NONFINITE),
        FaultCase("stuck sensor", "every encoder repeats one sample for 10 samples", "stuck",
                  samples=10),
        FaultCase("sampling jitter", "every period lasts td (1 +- 10 %), uniform", "jitter",
                  jitter=0.10),
        FaultCase("push", f"a {push:.3g} N m step on the joint for 0.3 s (10 % of its drive "
                  "limit)", "push", (j,), seconds=0.3, torque=push)))
