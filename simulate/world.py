"""The true plant of the closed loop, built from a scenario's world and one of its cases.

The robot the controller does not know: the model's links with the scenario's mass, centre of
mass and armature errors, the bodies fixed to links (a wearer's de Leva segments scaled to the
case, or a payload), joint friction (the model file's, times the world's friction scale), a
bounded continuous disturbance and the encoder that samples it. The same bodies give both plants:
a Pinocchio model (`pin_model`, the Python plant) and the standard parameters per joint frame
(`theta`, the C plant's input, derive/plant.py).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from smcgen.derive.errors import ModelError
from smcgen.derive.parameters import joint_frame_parameters
from smcgen.derive.robot import RobotModel
from smcgen.oracle.pinocchio_model import from_model

from .actuators import Drives, drives_of
from .exercise import Exercise
from .scenario import Case, WorldSpec, load_scenario

# de Leva 1996 Table 4 (male): segment length as a fraction of the 177 cm reference body (the
# reference's lengths), mass fraction, COM from the proximal joint as a fraction of the length,
# radii of gyration (two transverse, one longitudinal) as fractions of the length.
DE_LEVA = {
    "upper_arm": (0.2817 / 1.77, 0.0271, 0.5772, (0.285, 0.269, 0.158)),
    "forearm": (0.2689 / 1.77, 0.0162, 0.4574, (0.276, 0.265, 0.121)),
    "hand": (0.0862 / 1.77, 0.0061, 0.7900, (0.628, 0.513, 0.401)),
}


def segment(name: str, mass: float, height: float) -> tuple[float, float, float, np.ndarray]:
    """(length, mass, COM distance from the proximal joint, (It1, It2, Il)) of a segment."""
    len_frac, m_frac, com_frac, radii = DE_LEVA[name]
    length = len_frac * height
    m = m_frac * mass
    return length, m, com_frac * length, m * (np.array(radii) * length) ** 2


@dataclass
class World:
    """The true plant: bodies, friction, disturbance and the encoder."""

    model: RobotModel
    pin_model: pin.Model
    theta: np.ndarray  # (n, 11) standard parameters per joint frame (derive/plant.py)
    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_smoothing: float
    dis_amp: np.ndarray
    dis_frequency: np.ndarray
    dis_weight: np.ndarray
    dis_phase: np.ndarray
    resolution: np.ndarray  # rad (m) per encoder count at the joint
    noise_counts: float
    substeps: int  # RK4 steps per sample, never fewer than `stable_substeps`
    case: Case
    drives: Drives | None = None  # None: ideal rigid drives (simulate/actuators.py)
    stable_substeps: int = 1  # the fewest that integrate this world's friction stably

    def __post_init__(self) -> None:
        # Every step count asked of this world (the scenario's, --substeps, a criterion's
        # candidates, `replace`) is raised to the stable one: below it the integration, not
        # the robot, sets what the encoder reads.
        self.substeps = max(self.substeps, self.stable_substeps)
        self.data = self.pin_model.createData()
        # sin(w t + p) = sin(w t) cos p + cos(w t) sin p: two libm calls per frequency and time
        # instead of one per joint (the native loop does the same, in the same order).
        self._cos_phase = np.vectorize(math.cos)(self.dis_phase)
        self._sin_phase = np.vectorize(math.sin)(self.dis_phase)

    @property
    def subject(self) -> int:
        return self.case.number

    def disturbance(self, t: float) -> np.ndarray:
        total = 0.0
        for k, (w, f) in enumerate(zip(self.dis_weight, self.dis_frequency, strict=True)):
            x = 2 * math.pi * float(f) * t
            s, c = math.sin(x), math.cos(x)
            total = total + w * (s * self._cos_phase[k] + c * self._sin_phase[k])
        return self.dis_amp * total

    def friction(self, v: np.ndarray) -> np.ndarray:
        return self.viscous * v + self.coulomb * np.tanh(v / self.coulomb_smoothing)

    def acceleration(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        return pin.aba(self.pin_model, self.data, q, v, tau - self.friction(v))

    def encoder(self, q: np.ndarray, noise: np.ndarray) -> np.ndarray:
        """What the encoders read at q, given standard-normal draws `noise` (one per joint)."""
        noisy = q + self.noise_counts * self.resolution * noise
        return np.round(noisy / self.resolution) * self.resolution


def _bodies(model: RobotModel, spec: WorldSpec, case: Case) -> list[pin.Inertia]:
    """Each link's true body in its link frame: the perturbed link plus what is fixed to it."""
    out = []
    for i, link in enumerate(model.links):
        scale = 1.0 + spec.mass_error[i]
        out.append(pin.Inertia(link.mass * scale, link.com * (1.0 + spec.com_error[i]),
                               link.inertia * scale))
    for s in spec.wearer:
        assert case.wearer_mass is not None and case.wearer_height is not None
        _, m, c, (It1, It2, Il) = segment(s.segment, case.wearer_mass, case.wearer_height)
        axis = np.zeros(3)
        axis[s.axis] = 1.0
        moments = np.empty(3)  # the long axis gets Il, the other two It1, It2 in cyclic order
        moments[s.axis], moments[(s.axis + 1) % 3], moments[(s.axis + 2) % 3] = Il, It1, It2
        out[s.link] = out[s.link] + pin.Inertia(m, s.proximal + c * axis, np.diag(moments))
    for p in spec.payloads:
        m = p.mass * case.payload_scale
        out[p.link] = out[p.link] + pin.Inertia(m, p.com, np.diag(p.inertia * case.payload_scale))
    return out


def _added(values: np.ndarray | None) -> np.ndarray | float:
    return 0.0 if values is None else values


def build_world(model: RobotModel, spec: WorldSpec, case: Case) -> World:
    pm = from_model(model)
    bodies = _bodies(model, spec, case)
    armature = model.armature * (1.0 + spec.armature_error) + _added(spec.armature_added)
    drives = (None if spec.actuators is None
              else drives_of(spec.actuators, armature, spec.gear_ratio))
    # An elastic drive carries the rotor on its own side of the spring, not on the link.
    link_armature = 0 * armature if drives is not None and drives.elastic else armature
    for i, (link, body) in enumerate(zip(model.links, bodies, strict=True)):
        frame = pm.frames[pm.getFrameId(link.name)]
        pm.inertias[frame.parentJoint] = frame.placement.act(body)
        pm.armature[i] = link_armature[i]
    theta = joint_frame_parameters(model, bodies, link_armature)
    scale = case.wearer_mass / spec.dis_reference_mass if case.wearer_mass else 1.0
    viscous = (model.viscous + _added(spec.viscous_added)) * spec.friction_scale
    coulomb = (model.coulomb + _added(spec.coulomb_added)) * spec.friction_scale
    stable = stable_substeps(model, pm, viscous + coulomb / spec.coulomb_smoothing)
    return World(
        model=model, pin_model=pm, theta=theta, viscous=viscous, coulomb=coulomb,
        coulomb_smoothing=spec.coulomb_smoothing, stable_substeps=stable,
        dis_amp=spec.dis_amplitude * scale, dis_frequency=spec.dis_frequency,
        dis_weight=spec.dis_weight, dis_phase=spec.dis_phase,
        resolution=2 * np.pi / (spec.encoder_counts * spec.gear_ratio),
        noise_counts=spec.encoder_noise_counts, substeps=spec.substeps, case=case,
        drives=drives)


def scenario_world(model: RobotModel, case: int | None = None) -> tuple[World, Exercise]:
    """The world of case `case` (the scenario's first by default) and the exercise, from the
    model's scenario file (or the generic scenario)."""
    scenario = load_scenario(model)
    c = scenario.case(case) if case is not None else scenario.cases[0]
    return build_world(model, scenario.world, c), scenario.exercise


# Classical RK4 is stable on a decaying mode x' = -lambda x while lambda h <= 2.785; the step is
# kept within RK4_STABLE of it, a margin for the postures `_postures` does not visit.
RK4_STABLE = 2.5
MAX_STABLE_SUBSTEPS = 4000  # beyond: a world no fixed step integrates in reasonable time
POSTURES = 32


def stable_substeps(model: RobotModel, pin_model: pin.Model, slope: np.ndarray) -> int:
    """The fewest RK4 steps per sample that keep the friction's stiffest mode stable.

    Near rest the world's friction viscous v + coulomb tanh(v / smoothing) is a damper of
    `slope` = viscous + coulomb / smoothing, and on a light joint it is stiff: a hobby arm's
    gripper (4.8e-5 kg m^2 against 0.7 N m over 0.01 rad/s) decays at 1.5e6 /s: lambda h = 74
    at td/10, where RK4 needs at most 2.785. Beyond it the joint's simulated velocity chatters
    by 0.07 rad/s at rest, and everything downstream (a recording, its identification, Table 3)
    describes the integrator. The mode's rate is the largest eigenvalue of M(q)^-1 diag(slope),
    taken over the range's postures."""
    if model.controller is None or not np.any(slope > 0):
        return 1
    td = model.controller.sample_time
    data = pin_model.createData()
    m = np.array([pin.crba(pin_model, data, q) for q in _postures(model)])
    m = np.triu(m) + np.swapaxes(np.triu(m, 1), 1, 2)
    # the eigenvalues of M^-1 D are those of the symmetric L^-1 D L^-T (M = L L^T); one
    # batched call per step over the postures
    li = np.linalg.inv(np.linalg.cholesky(m))
    rates = np.linalg.eigvalsh(li @ (slope[:, None] * np.swapaxes(li, 1, 2)))[:, -1]
    k = int(np.argmax(rates))
    # rounded first, so that the last bit of an eigenvalue (which a BLAS kernel may change)
    # never moves the count
    need = math.ceil(round(float(rates[k]) * td / RK4_STABLE, 6))
    if need > MAX_STABLE_SUBSTEPS:
        # the joint the mode is mostly: the largest of M^-1's diagonal times the slope
        j = int(np.argmax(slope * np.einsum("kji,kji->ki", li, li)[k]))
        raise ModelError(model.path, "world.coulomb_smoothing", (
            f"the friction at rest ({slope[j]:.3g} {model.joints[j].motion.effort_unit} per "
            f"{model.joints[j].motion.position_unit}/s at {model.joints[j].name}, viscous plus "
            "Coulomb over the smoothing) is too stiff for the world's fixed-step RK4: "
            f"{need:,} steps per sample, at most {MAX_STABLE_SUBSTEPS:,} (in this model's "
            "scenario: a larger [world] coulomb_smoothing, or less friction on so light a "
            "joint)"))
    return max(1, need)


def _postures(model: RobotModel) -> list[np.ndarray]:
    """The middle of each joint's range and POSTURES fixed draws across it (a full turn, or
    half a metre, where a joint has no range)."""
    span = np.array([math.pi if j.motion.position_unit == "rad" else 0.5 for j in model.joints])
    lo = np.where(np.isfinite(model.q_min), model.q_min, -span)
    hi = np.where(np.isfinite(model.q_max), model.q_max, span)
    draws = np.random.default_rng(0).uniform(size=(POSTURES, model.n))
    return [0.5 * (lo + hi), *(lo + u * (hi - lo) for u in draws)]
