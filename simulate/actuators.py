"""The drives between the controller and the robot: what a rigid ideal torque source leaves out.

Five elements, each optional and read from a scenario's `[actuators]` table, every number with
its source in the file:

- **elasticity**: the harmonic drive as a torsional spring between the rotor and the link, with
  the catalogue's three-segment stiffness (K1 up to T1, K2 up to T2, K3 beyond), a viscous
  damping and, optionally, a lost motion (backlash, the dead-zone model: no torque inside
  it). The rotor's reflected inertia (the model's armature, with the world's error) moves from
  the link to the motor side; friction stays at the output, where the rigid world has it, so
  the element changes the compliance and nothing else.
- **motor encoder**: the position the controller receives is the rotor's (at link scale,
  through the gear), not the link's; only different from the link with elasticity.
- **current loop**: the torque the motor makes follows the command through a first-order lag
  of the stated bandwidth, after a saturation at the drive's limit.
- **ripple**: commutation ripple proportional to the torque and cogging independent of it,
  each a sinusoid of the motor angle with a stated number of periods per motor revolution.
- **delay**: the command computed at sample k reaches the drive at sample k + d.

All quantities are at the output (link) side: a motor angle is the link-scale rotor position
times the gear ratio. The state of a driven plant is (q, v, theta, omega, tau_m): link position
and velocity, rotor position and velocity (link scale) and the current loop's torque; the
elements not present leave their parts of it constant. The native loop (runtime_c/sim) does
the same operations in the same order.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import pinocchio as pin

from .rk4 import rk4

ELEMENTS = ("elasticity", "motor_encoder", "current_loop", "ripple", "delay")
MAX_DELAY = 8  # samples: SMC_SIM_MAX_DELAY of the native loop
# Per-joint parameters as the native loop reads them (smc_sim.h, smc_sim_drive_param).
PARAMS = ("k1", "k2", "k3", "t1", "t2", "damping", "inertia", "bandwidth", "limit", "ripple",
          "ripple_wavenumber", "cogging", "cogging_wavenumber", "backlash")
ELASTIC, CURRENT_LOOP, MOTOR_ENCODER = 1, 2, 4  # SMC_SIM_* flags


@dataclass(frozen=True)
class Elasticity:
    t1: np.ndarray  # N m, end of the first stiffness segment
    t2: np.ndarray  # N m, end of the second
    k1: np.ndarray  # N m/rad
    k2: np.ndarray
    k3: np.ndarray
    damping: np.ndarray  # N m s/rad
    backlash: np.ndarray | None = None  # rad of lost motion in all (None: none)


@dataclass(frozen=True)
class CurrentLoop:
    bandwidth_hz: np.ndarray
    limit: np.ndarray  # N m at the output


@dataclass(frozen=True)
class Ripple:
    amplitude: np.ndarray  # fraction of the torque
    per_revolution: np.ndarray  # periods per motor revolution
    cogging: np.ndarray  # N m at the output
    cogging_per_revolution: np.ndarray


@dataclass(frozen=True)
class ActuatorSpec:
    """A scenario's drives, as read (simulate/scenario.py); `only` keeps a subset."""

    elasticity: Elasticity | None = None
    motor_encoder: bool = False
    current_loop: CurrentLoop | None = None
    ripple: Ripple | None = None
    delay_samples: int = 0

    @property
    def elements(self) -> tuple[str, ...]:
        present = {"elasticity": self.elasticity is not None,
                   "motor_encoder": self.motor_encoder,
                   "current_loop": self.current_loop is not None,
                   "ripple": self.ripple is not None, "delay": self.delay_samples > 0}
        return tuple(e for e in ELEMENTS if present[e])

    def only(self, elements: tuple[str, ...]) -> ActuatorSpec:
        unknown = set(elements) - set(ELEMENTS)
        if unknown:
            raise ValueError(f"unknown actuator elements {sorted(unknown)}")
        return ActuatorSpec(
            elasticity=self.elasticity if "elasticity" in elements else None,
            motor_encoder=self.motor_encoder and "motor_encoder" in elements,
            current_loop=self.current_loop if "current_loop" in elements else None,
            ripple=self.ripple if "ripple" in elements else None,
            delay_samples=self.delay_samples if "delay" in elements else 0)

    def scaled(self, stiffness: float = 1.0, bandwidth: float = 1.0,
               delay: int | None = None) -> ActuatorSpec:
        """The same drives with the springs and the current loop's bandwidth scaled (a
        campaign's draw) and another delay."""
        e, c = self.elasticity, self.current_loop
        return replace(
            self,
            elasticity=None if e is None else replace(
                e, k1=e.k1 * stiffness, k2=e.k2 * stiffness, k3=e.k3 * stiffness),
            current_loop=None if c is None else replace(c, bandwidth_hz=c.bandwidth_hz
                                                        * bandwidth),
            delay_samples=self.delay_samples if delay is None else delay)


@dataclass(frozen=True)
class Drives:
    """A world's drives as numbers per joint (`params`: n x len(PARAMS), the native loop's
    layout), the flags of the elements present and the delay."""

    params: np.ndarray
    flags: int
    delay: int

    def column(self, name: str) -> np.ndarray:
        return self.params[:, PARAMS.index(name)]

    @property
    def elastic(self) -> bool:
        return bool(self.flags & ELASTIC)

    @property
    def motor_encoder(self) -> bool:
        return bool(self.flags & MOTOR_ENCODER)

    def resonance_hz(self, link_inertia: np.ndarray) -> np.ndarray:
        """Each joint's two-inertia resonance in the low-torque segment with the link's
        inertia `link_inertia` about its axis: sqrt(K1 (1/J_m + 1/J_l)) / 2 pi."""
        k1, jm = self.column("k1"), self.column("inertia")
        return np.sqrt(k1 * (1 / jm + 1 / link_inertia)) / (2 * np.pi)


def drives_of(spec: ActuatorSpec, armature: np.ndarray, gear_ratio: np.ndarray) -> Drives:
    """The per-joint numbers of `spec` for a world whose rotors have `armature` (reflected,
    kg m^2) behind `gear_ratio`."""
    n = armature.size
    p = np.zeros((n, len(PARAMS)))
    col = {name: i for i, name in enumerate(PARAMS)}
    flags = 0
    p[:, col["inertia"]] = armature
    if spec.elasticity is not None:
        e = spec.elasticity
        for name in ("k1", "k2", "k3", "t1", "t2", "damping"):
            p[:, col[name]] = getattr(e, name)
        if e.backlash is not None:
            p[:, col["backlash"]] = e.backlash
        flags |= ELASTIC
    if spec.current_loop is not None:
        p[:, col["bandwidth"]] = 2 * np.pi * spec.current_loop.bandwidth_hz
        p[:, col["limit"]] = spec.current_loop.limit
        flags |= CURRENT_LOOP
    if spec.ripple is not None:
        r = spec.ripple
        p[:, col["ripple"]] = r.amplitude
        p[:, col["ripple_wavenumber"]] = r.per_revolution * gear_ratio
        p[:, col["cogging"]] = r.cogging
        p[:, col["cogging_wavenumber"]] = r.cogging_per_revolution * gear_ratio
    if spec.motor_encoder:
        flags |= MOTOR_ENCODER
    return Drives(params=p, flags=flags, delay=spec.delay_samples)


def spring_torque(d: Drives, phi: np.ndarray) -> np.ndarray:
    """The catalogue's three-segment torque of a windup phi (rad at the output), odd in phi."""
    k1, k2, k3, t1, t2 = (d.column(c) for c in ("k1", "k2", "k3", "t1", "t2"))
    a = np.abs(phi)
    phi1 = t1 / k1
    phi2 = phi1 + (t2 - t1) / k2
    t = np.where(a <= phi1, k1 * a, np.where(a <= phi2, t1 + k2 * (a - phi1),
                                             t2 + k3 * (a - phi2)))
    return np.copysign(t, phi)


def transmitted(d: Drives, phi: np.ndarray, dphi: np.ndarray) -> np.ndarray:
    """The torque across the drive at windup phi and windup rate dphi: the spring and its
    damping once the lost motion (backlash b, the dead-zone model) is taken up, nothing
    inside it."""
    half = 0.5 * d.column("backlash")
    contact = (half == 0) | (np.abs(phi) > half)
    eff = phi - np.minimum(np.maximum(phi, -half), half)
    return np.where(contact, spring_torque(d, eff) + d.column("damping") * dphi, 0.0)


def windup(d: Drives, torque: np.ndarray) -> np.ndarray:
    """The catalogue's torsion angle at `torque` (its calculation of the torsion angle): the
    inverse of `spring_torque`, written from the catalogue's formula, not from that function."""
    k1, k2, k3, t1, t2 = (d.column(c) for c in ("k1", "k2", "k3", "t1", "t2"))
    a = np.abs(torque)
    phi = np.where(a <= t1, a / k1, np.where(a <= t2, t1 / k1 + (a - t1) / k2,
                                             t1 / k1 + (t2 - t1) / k2 + (a - t2) / k3))
    return np.copysign(phi, torque)


# libm's sin, as the native loop calls it: numpy's vectorised sin may differ in the last bit,
# and at a ripple's arguments (thousands of rad) one bit moves an encoder count within a run.
_libm_sin = np.frompyfunc(math.sin, 1, 1)


def _sin(x: np.ndarray) -> np.ndarray:
    return _libm_sin(x).astype(float)


class DrivenPlant:
    """The Python loop's driven plant: holds the drive state between samples and the delay
    line, and advances (q, v) like simulate/loop.py's `advance` (RK4, torque held)."""

    def __init__(self, world: Any) -> None:
        self.world = world
        d: Drives = world.drives
        self.d = d
        n = world.model.n
        self.theta: np.ndarray | None = None
        self.omega = np.zeros(n)
        self.tau_m = np.zeros(n)
        self.line: deque[np.ndarray] = deque([np.zeros(n)] * d.delay)

    def start(self, q: np.ndarray) -> None:
        """At rest at q with the springs unwound and no current: the rigid loop's start."""
        self.theta = q.copy()
        self.omega[:] = 0.0
        self.tau_m[:] = 0.0

    def sensed(self, q: np.ndarray) -> np.ndarray:
        """The position the encoder reads: the rotor's with a motor encoder, else the link's."""
        assert self.theta is not None
        return self.theta if self.d.motor_encoder and self.d.elastic else q

    def command(self, tau: np.ndarray) -> np.ndarray:
        """The command the drive receives this sample: `tau` delayed by the delay line."""
        if not self.d.delay:
            return tau
        self.line.append(np.array(tau, dtype=float))
        return self.line.popleft()

    def derivative(self, x: tuple[np.ndarray, ...], tau: np.ndarray, load: np.ndarray
                   ) -> tuple[np.ndarray, ...]:
        """d/dt of (q, v, theta, omega, tau_m) with the command `tau` and `load` (the human
        disturbance and any extra effort) against the link."""
        q, v, th, om, tm = x
        d, w = self.d, self.world
        if d.flags & CURRENT_LOOP:
            lim = d.column("limit")
            dtm = d.column("bandwidth") * (np.minimum(np.maximum(tau, -lim), lim) - tm)
            motor = tm
        else:
            dtm = np.zeros_like(tm)
            motor = tau
        angle = th if d.elastic else q
        made = (motor * (1.0 + d.column("ripple") * _sin(d.column("ripple_wavenumber") * angle))
                + d.column("cogging") * _sin(d.column("cogging_wavenumber") * angle))
        if d.elastic:
            ts = transmitted(d, th - q, om - v)
            a = pin.aba(w.pin_model, w.data, q, v, ts - load - w.friction(v))
            return v, a, om, (made - ts) / d.column("inertia"), dtm
        a = pin.aba(w.pin_model, w.data, q, v, made - load - w.friction(v))
        return v, a, np.zeros_like(om), np.zeros_like(om), dtm

    def step_state(self, x: tuple[np.ndarray, ...], tau: np.ndarray, t: float, h: float,
                   substeps: int, extra: Callable[[float, np.ndarray, np.ndarray], Any] | None
                   ) -> tuple[np.ndarray, ...]:
        """`substeps` RK4 steps of the whole state from time t, the command held."""
        w = self.world
        load = extra or (lambda _t, _q, _v: 0.0)
        return rk4(lambda ts, y, d: self.derivative(y, tau, d + load(ts, y[0], y[1])),
                   w.disturbance, x, t, h, substeps)

    def advance(self, _world: Any, q: np.ndarray, v: np.ndarray, tau: np.ndarray, t: float,
                h: float, substeps: int,
                extra: Callable[[float, np.ndarray, np.ndarray], Any] | None = None
                ) -> tuple[np.ndarray, np.ndarray]:
        """One sample: the command through the delay line, then the plant (the loop's `Plant`
        signature, so simulate/loop.py drives it as it drives the rigid plant)."""
        assert self.theta is not None
        applied = self.command(tau)
        x = self.step_state((q, v, self.theta, self.omega, self.tau_m), applied, t, h,
                            substeps, extra)
        q, v, self.theta, self.omega, self.tau_m = x
        return q, v

    @property
    def state(self) -> np.ndarray:
        """(theta, omega, tau_m) now, as the native loop logs them."""
        assert self.theta is not None
        return np.concatenate([self.theta, self.omega, self.tau_m])
