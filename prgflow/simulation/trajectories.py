"""The paper's five flight shapes as smooth, time-parametrised quadrotor motion.

Each shape is a list of 3D curve segments ``c(u), u in [0, 1]``.  Every
segment is flown from rest to rest along its arc length with the 7th-order
"minimum-snap" progress ``s(tau) = 35 tau^4 - 84 tau^5 + 70 tau^6 - 20 tau^7``,
whose velocity, acceleration and jerk vanish at both ends, so segments
(straight sides of the square, the two arcs of the moon) join smoothly and the
IMU sees no jumps.  A hover precedes and follows the flight.  The horizontal
size of each shape is solved so that its 3D length equals the paper's
(Table "TrajEval", read from prgflow.paper); segment durations give the
paper's mean speed of about 0.5 m/s (peak 2.19 x mean, about 1.1 m/s, under the
paper's 1.5 m/s top speed).

Attitude follows from differential flatness (Mellinger & Kumar, ICRA 2011,
eq. 6-8): the thrust axis is ``z_B = (a + g e_z) / |a + g e_z|``; with the
heading ``x_C = (cos psi, sin psi, 0)``, ``y_B = z_B x x_C / |.|`` and
``x_B = y_B x z_B``.  A small, seeded roll/pitch excitation (sum of sinusoids,
zero during the hovers) and a slow yaw swing are added on top.

Convention:
    world ``W`` z up, gravity ``-g e_z`` (g = 9.81); the flying volume is
    ``x in [-3, 3], y in [-2.75, 2.75], z in [0, 3.5]`` m (6 x 5.5 x 3.5 m).
    Rotations are ``W_R_B`` (body FLU -> world); angular velocity and specific
    force are in body coordinates, as an IMU measures them.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy.interpolate import make_interp_spline
from scipy.optimize import brentq
from scipy.spatial.transform import Rotation

from prgflow.errors import ConfigError
from prgflow.paper import paper_value
from prgflow.registry import Registry

GRAVITY = 9.81
VOLUME_M = ((-3.0, 3.0), (-2.75, 2.75), (0.0, 3.5))

Curve = Callable[[np.ndarray], np.ndarray]  # u [n] in [0, 1] -> points [n, 3]


@dataclass(frozen=True)
class Shape:
    """A named shape: ``build(size) -> segments``, and the paper's length of it."""

    name: str
    build: Callable[[float], list[Curve]]
    paper_length_m: float


TRAJECTORIES: Registry[Shape] = Registry("trajectory")


def _shape(name: str):
    """Register a shape; its length is the paper's (Table "TrajEval", :mod:`prgflow.paper`)."""
    def deco(build: Callable[[float], list[Curve]]) -> Callable[[float], list[Curve]]:
        TRAJECTORIES.add(name, Shape(name, build, paper_value("TrajEval", name, "length_m")))
        return build

    return deco


def _stack(x: np.ndarray, y: np.ndarray, z: np.ndarray) -> np.ndarray:
    return np.stack([x, y, z], axis=-1)


@_shape("circle")
def _circle(r: float) -> list[Curve]:
    # one loop of radius r, climbing 1.4 -> 2.0 m and back down to 1.4 m
    return [lambda u: _stack(r * np.cos(2 * np.pi * u), r * np.sin(2 * np.pi * u), 1.7 - 0.3 * np.cos(2 * np.pi * u))]


@_shape("moon")
def _moon(h: float) -> list[Curve]:
    # crescent: horns at (0.6h, +-h); outer arc through (-0.9h, 0), inner arc through (0, 0)
    def arc(w: float, z0: float, z1: float, reverse: bool) -> Curve:
        # circle through (0, +-h) and (-w, 0): centre (c, 0), radius c + w
        c = (h * h - w * w) / (2 * w)
        radius = c + w
        phi0 = np.arctan2(h, -c)

        def curve(u: np.ndarray) -> np.ndarray:
            uu = 1 - u if reverse else u
            th = phi0 + uu * (2 * np.pi - 2 * phi0)
            return _stack(0.6 * h + c + radius * np.cos(th), radius * np.sin(th), z0 + (z1 - z0) * u)

        return curve

    return [arc(1.5 * h, 1.2, 2.0, reverse=False), arc(0.6 * h, 2.0, 1.2, reverse=True)]


@_shape("line")
def _line(a: float) -> list[Curve]:
    # straight along x with a climb of 0.8 m
    return [lambda u: _stack(-a / 2 + a * u, np.zeros_like(u), 1.2 + 0.8 * u)]


@_shape("figure8")
def _figure8(a: float) -> list[Curve]:
    # lemniscate of Gerono x = a sin(t), y = a sin(t) cos(t), from the crossing point
    return [
        lambda u: _stack(
            a * np.sin(2 * np.pi * u), 0.8 * a * np.sin(2 * np.pi * u) * np.cos(2 * np.pi * u), 1.6 + 0.3 * np.sin(4 * np.pi * u)
        )
    ]


@_shape("square")
def _square(a: float) -> list[Curve]:
    corners = np.array([[-a / 2, -a / 2, 1.2], [a / 2, -a / 2, 1.6], [a / 2, a / 2, 2.0], [-a / 2, a / 2, 1.6], [-a / 2, -a / 2, 1.2]])

    def side(p0: np.ndarray, p1: np.ndarray) -> Curve:
        return lambda u: p0 + (p1 - p0) * np.asarray(u)[:, None]

    return [side(corners[i], corners[i + 1]) for i in range(4)]


def min_snap_progress(tau: np.ndarray) -> np.ndarray:
    """Rest-to-rest progress ``s(tau)`` on [0, 1] with zero velocity, acceleration and jerk at both ends."""
    tau = np.clip(tau, 0.0, 1.0)
    return tau**4 * (35 - 84 * tau + 70 * tau**2 - 20 * tau**3)


def curve_length(curve: Curve, n: int = 20001) -> float:
    p = curve(np.linspace(0.0, 1.0, n))
    return float(np.linalg.norm(np.diff(p, axis=0), axis=1).sum())


def _arc_length_sampler(curve: Curve, n: int = 20001) -> tuple[Callable[[np.ndarray], np.ndarray], float]:
    """``(p(s), L)``: the curve as a function of the travelled share ``s in [0, 1]`` of its length ``L``."""
    u = np.linspace(0.0, 1.0, n)
    p = curve(u)
    cum = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(p, axis=0), axis=1))])
    length = float(cum[-1])
    return (lambda s: curve(np.interp(np.asarray(s) * length, cum, u))), length


def _solve_size(shape: Shape) -> float:
    def err(size: float) -> float:
        return sum(curve_length(c, 4001) for c in shape.build(size)) - shape.paper_length_m

    return float(brentq(err, 0.05, 20.0, xtol=1e-6))


@dataclass(frozen=True)
class TrajectoryConfig:
    mean_speed_m_s: float = 0.5  # paper: average velocity about 0.5 m/s
    hover_s: float = 1.0  # level, still hover before and after the flight
    roll_pitch_excitation_deg: float = 1.5  # amplitude of each of two sinusoids per axis
    yaw_swing_deg: float = 10.0
    spline_rate_hz: float = 250.0  # samples of the position spline (k = 5)

    def __post_init__(self) -> None:
        if self.mean_speed_m_s <= 0 or self.hover_s < 0:
            raise ConfigError("mean_speed_m_s must be positive and hover_s non-negative")


@dataclass
class Trajectory:
    """A smooth flight; evaluate at any times ``t [n]`` (seconds from the start)."""

    name: str
    duration: float
    length_m: float
    hover_s: float
    _spline: object = field(repr=False)  # BSpline k=5 of position
    _excite: np.ndarray = field(repr=False)  # [2 axes, 2 terms, (amp rad, freq Hz, phase)]
    _yaw: tuple[float, float, float, float] = field(repr=False)  # psi0, amp, freq, phase

    def position(self, t: np.ndarray) -> np.ndarray:
        return self._spline(np.clip(t, 0, self.duration))

    def velocity(self, t: np.ndarray) -> np.ndarray:
        return self._spline(np.clip(t, 0, self.duration), 1)

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        return self._spline(np.clip(t, 0, self.duration), 2)

    def _envelope(self, t: np.ndarray) -> np.ndarray:
        # 0 during the hovers, ramps smoothly to 1 over one second of flight
        rise = min_snap_progress(t - self.hover_s)
        fall = min_snap_progress(self.duration - self.hover_s - t)
        return rise * fall

    def yaw(self, t: np.ndarray) -> np.ndarray:
        psi0, amp, freq, phase = self._yaw
        return psi0 + self._envelope(t) * amp * np.sin(2 * np.pi * freq * t + phase)

    def rotation(self, t: np.ndarray) -> Rotation:
        """``W_R_B(t)``: flatness attitude (module docstring) times the roll/pitch excitation."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        thrust = self.acceleration(t) + np.array([0.0, 0.0, GRAVITY])
        z_b = thrust / np.linalg.norm(thrust, axis=1, keepdims=True)
        psi = self.yaw(t)
        x_c = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], axis=1)
        y_b = np.cross(z_b, x_c)
        y_b /= np.linalg.norm(y_b, axis=1, keepdims=True)
        x_b = np.cross(y_b, z_b)
        flat = Rotation.from_matrix(np.stack([x_b, y_b, z_b], axis=2))
        env = self._envelope(t)
        ex = self._excite
        roll = env * sum(ex[0, k, 0] * np.sin(2 * np.pi * ex[0, k, 1] * t + ex[0, k, 2]) for k in range(ex.shape[1]))
        pitch = env * sum(ex[1, k, 0] * np.sin(2 * np.pi * ex[1, k, 1] * t + ex[1, k, 2]) for k in range(ex.shape[1]))
        return flat * Rotation.from_euler("xy", np.stack([roll, pitch], axis=1))

    def angular_velocity(self, t: np.ndarray, h: float = 1e-4) -> np.ndarray:
        """Body rates ``w_B = vee(R^T dR/dt)`` by a central difference on SO(3) (error O(h^2))."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        return (self.rotation(t - h).inv() * self.rotation(t + h)).as_rotvec() / (2 * h)

    def specific_force(self, t: np.ndarray) -> np.ndarray:
        """What an ideal accelerometer reads, ``f_B = W_R_B^T (a + g e_z)`` (+g z when level and still)."""
        t = np.atleast_1d(np.asarray(t, dtype=np.float64))
        return self.rotation(t).inv().apply(self.acceleration(t) + np.array([0.0, 0.0, GRAVITY]))


def make_trajectory(name: str, seed: int = 0, config: TrajectoryConfig = TrajectoryConfig()) -> Trajectory:
    """The registered shape ``name`` flown as a :class:`Trajectory` (excitation seeded by ``seed``)."""
    shape = TRAJECTORIES.get(name)
    segments = shape.build(_solve_size(shape))
    samplers = [_arc_length_sampler(c) for c in segments]
    seg_durations = [length / config.mean_speed_m_s for _s, length in samplers]
    duration = 2 * config.hover_s + sum(seg_durations)
    t = np.linspace(0.0, duration, int(np.ceil(duration * config.spline_rate_hz)) + 1)
    pos = np.empty((len(t), 3))
    start = config.hover_s
    pos[t < start] = samplers[0][0](np.zeros(1))
    for (sample, _length), dur in zip(samplers, seg_durations):
        sel = t >= start
        pos[sel] = sample(min_snap_progress((t[sel] - start) / dur))
        start += dur
    rng = np.random.default_rng([seed, 7])
    amp = np.deg2rad(config.roll_pitch_excitation_deg)
    excite = np.stack(
        [rng.uniform(0.5, 1.0, (2, 2)) * amp, rng.uniform(0.2, 0.8, (2, 2)), rng.uniform(0, 2 * np.pi, (2, 2))], axis=-1
    )
    yaw = (float(rng.uniform(-np.pi, np.pi)), np.deg2rad(config.yaw_swing_deg), 1.0 / max(duration, 1.0), float(rng.uniform(0, 2 * np.pi)))
    return Trajectory(
        name=name,
        duration=float(duration),
        length_m=float(sum(length for _s, length in samplers)),
        hover_s=config.hover_s,
        _spline=make_interp_spline(t, pos, k=5),
        _excite=excite,
        _yaw=yaw,
    )
