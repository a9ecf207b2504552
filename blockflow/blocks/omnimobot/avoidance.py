"""Collision avoidance with the laser scanner (thesis 4.4.1).

Frames: {S} the scanner (x along its 0° ray, y to the left), {S'} parallel to {S} with its
origin at the robot centre P, so that `^S'P = ^S P + ^S'P_OS` (4-6), |P_OS| = 0.2075 m; {S'}
is turned by `phi_LS = pi` against the robot frame {L} (4-11), and by `phi_GL + phi_LS`
against {G} (4-12).

Blocks:
- `collision_detection` (4.4.1.1, (4-2)..(4-6)): the important obstacle points of a scan.
- `safety_velocity_desired` (4.4.1.3, (4-9), (4-10)): the command with its radial parts
  towards the obstacles limited by their distance.
- `to_scanner_frame` / `from_scanner_frame` (4-11), (4-12): velocities {L} or {G} <-> {S'}.

Obstacle lists have a fixed shape (max_obstacles, 2), unused rows NaN, plus a `count`.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from ...block import Block, BlockParams, Input, Output, PortSpec
from ...registry import register
from ...units import Seconds
from .robot import PHI_LS, SCANNER_OFFSET


class CollisionDetectionParams(BlockParams):
    danger_radius: float = Field(1.5, gt=0, description="[m] points nearer than this to the "
                                 "robot centre (origin of {S'}) are kept (4.4.1.1): the R = 1 m "
                                 "of safety_velocity_desired plus what the robot can travel "
                                 "before the next scan arrives (~0.34 s at up to 1.5 m/s)")
    scanner_offset: tuple[float, float] = Field(SCANNER_OFFSET, description="^S'P_OS [m], (4-6)")
    max_obstacles: int = Field(32, ge=1, description="rows of the obstacle output")
    tangent_tolerance: float = Field(0.01, ge=0, description="[m] a point must lie this much in "
                                     "front of a tangent to count (the URG's +-10 mm accuracy)")


@register("collision_detection")
class CollisionDetection(Block):
    """The important points of a scan, in {S'} (4.4.1.1, (4-2)..(4-6)).

    Keep the points inside the danger zone; take the nearest, draw the tangent to its ray
    (m_t = -1/tan(alpha_d) (4-3), q_t = -m_t x_d + y_d (4-4)) and intersect every kept ray
    with it (x_s = q_t / (m_d - m_t) (4-5)); a point lying in front of the tangent
    (|x_s| > |x|) is important too. Repeat from the nearest point still in front of every
    tangent so far. In vector form, with u the unit ray of the tangent point at distance d,
    a point q is in front iff q . u < d (no slopes, so no singularity at 0 or 90 degrees; a
    point behind the origin, q . u <= 0, is always in front). Output translated by P_OS (4-6).

    Deviation from the thesis: the test runs in {S'}, i.e. after the translation (4-6), so
    that "nearest" and "in front" refer to the robot centre, as the distances of
    `safety_velocity_desired` do; run in {S} it can drop the point nearest to the centre.
    Each kept point p is then the foot of its tangent line, whose normal is p / |p|. "The
    nearest" is the middle of the run of rays within the tolerance of the nearest distance
    (see `select_important`), so that a wall's foot point is found despite mm rounding/noise.

    A point counts as in front only if it is more than `tangent_tolerance` in front (so a
    wall's points, measured to +-10 mm, do not all count), and every kept point is reported
    that much nearer to the centre, along its ray: then every dropped point lies behind the
    tangent of a reported one, and keeping off the reported tangents keeps off them all.
    """

    Params = CollisionDetectionParams
    ranges = Input(None, doc="distances along each ray in {S}, NaN for no echo", unit="m")
    angles = Input(None, doc="ray angles in {S}, counter-clockwise from x", unit="rad")
    obstacles = Output(lambda p: (p.max_obstacles, 2), finite=False,
                       doc="important points in {S'}, NaN rows unused, nearest first", unit="m")
    count = Output((), doc="number of valid rows in obstacles")

    def setup(self):
        if self.ranges.shape != self.angles.shape or len(self.ranges.shape) != 1:
            raise ValueError(f"inputs 'ranges' {self.ranges.shape} and "
                             f"'angles' {self.angles.shape} must be vectors of one length")
        self._offset = np.array(self.p.scanner_offset, dtype=float)
        self.dropped = 0
        """Important points beyond max_obstacles, summed over the run."""

    def step(self, t):
        ranges, angles = np.asarray(self.ranges.value), np.asarray(self.angles.value)
        points = np.empty((ranges.shape[0], 2))
        np.multiply(ranges, np.cos(angles), out=points[:, 0])
        np.multiply(ranges, np.sin(angles), out=points[:, 1])
        points += self._offset
        important = select_important(points, self.p.danger_radius, self.p.tangent_tolerance)
        n = min(len(important), self.p.max_obstacles)
        self.dropped += len(important) - n
        out = self.obstacles.value
        out.fill(np.nan)
        kept = points[important[:n]]
        if self.p.tangent_tolerance and n:    # pull in by the tolerance (see the docstring)
            dist = np.hypot(kept[:, 0], kept[:, 1])
            kept *= (np.maximum(dist - self.p.tangent_tolerance, 0.0) / dist)[:, None]
        out[:n] = kept
        self.count.value = float(n)

    def summary(self):
        return {"dropped_obstacles": self.dropped}


def select_important(points: np.ndarray, radius: float, tolerance: float = 0.0) -> list[int]:
    """Indices of the important points (4.4.1.1), nearest first.

    `points` (N, 2) in the test frame and in scan order, NaN rows ignored. A point is kept if
    it is nearer than `radius` and lies more than `tolerance` in front of the tangent of
    every point chosen before it. Of the unbroken run of neighbouring rays around the nearest
    point that are at most `tolerance` farther, the one nearest to the run's middle direction
    (that of the mean of its two ends) is taken: on a wall, whose distances near the foot
    point differ by less than the sensor's resolution or noise, the plain nearest is off to
    one side, and its tilted tangent would push the robot sideways along the wall.
    """
    dist = np.hypot(points[:, 0], points[:, 1])
    with np.errstate(invalid="ignore"):
        candidate = dist < radius
    chosen: list[int] = []
    last = len(dist) - 1
    while candidate.any():
        nearest = int(np.flatnonzero(candidate)[np.argmin(dist[candidate])])
        limit = dist[nearest] + tolerance
        low = high = nearest
        while low > 0 and candidate[low - 1] and dist[low - 1] <= limit:
            low -= 1
        while high < last and candidate[high + 1] and dist[high + 1] <= limit:
            high += 1
        if high > low:                     # the ray nearest to the run's middle direction
            mid = points[low] + points[high]
            run = slice(low, high + 1)
            cosine = (points[run, 0] * mid[0] + points[run, 1] * mid[1]) / dist[run]
            i = low + int(np.argmax(cosine))
        else:
            i = nearest
        chosen.append(i)
        candidate[i] = False
        d = dist[i]
        if d <= 1e-12:
            continue                       # a point at the origin has no tangent
        along = points[:, 0] * (points[i, 0] / d) + points[:, 1] * (points[i, 1] / d)
        with np.errstate(invalid="ignore"):
            candidate &= along < d - tolerance
    return chosen


class SafetyVelocityParams(BlockParams):
    min_distance: float = Field(0.4, ge=0, description="r [m]: no approach nearer than this")
    danger_radius: float = Field(1.0, gt=0, description="R [m]: radius of the danger zone")
    max_deceleration: float = Field(4.0, gt=0, description="a_max [m/s^2], law 'braking' (4-10)")
    max_velocity: float = Field(2.0, gt=0, description="V_max [m/s], law 'proportional' (4-9)")
    law: Literal["proportional", "braking"] = Field(
        "proportional", description="radial limit: proportional (4-9) or braking distance (4-10)")
    max_passes: int = Field(8, ge=1, description="passes over the obstacles before giving up "
                            "and stopping (the thesis makes one)")
    max_age: Seconds = Field(0.5, gt=0, description="[s] obstacle data older than this (input "
                             "'age'; a silent scanner) stops the translation")
    blind_speed: float | None = Field(0.0, ge=0, description="[m/s] largest speed allowed "
                                      "towards -x of {S'}, the side the scanner's 240 deg "
                                      "field of view does not cover; null: no limit (thesis)")

    @field_validator("danger_radius")
    @classmethod
    def _outside_r(cls, value, info):
        r = info.data.get("min_distance", 0.4)
        if value <= r:
            raise ValueError(f"danger_radius R = {value} m must exceed min_distance r = {r} m")
        return value


@register("safety_velocity_desired")
class SafetyVelocityDesired(Block):
    """A collision-free velocity command in {S'} (4.4.1.3, Fig. 64, 65).

    The command is split, per obstacle, into a radial part (towards the obstacle) and a
    tangential part; only the radial part is limited, to v(s) from the distance s:
    proportional v = V_max (s - r) / (R - r) (4-9) or braking v = sqrt(2 a_max (s - r))
    (4-10), and 0 for s <= r; at most (s - r) / dt, so that one control period cannot carry
    the robot past r (near r the square root falls slower than the gap). The obstacles are taken in order of their angle to the command,
    smallest first; each later one acts on the already reduced command. The tangential parts
    stay, so the robot slides round an obstacle (Fig. 66) and stops where several block the
    way (Fig. 67). A rotation rate (third component) passes through.

    Addition to the thesis: one pass can push the command back over an earlier obstacle's
    limit; the passes repeat until no limit is exceeded (at most max_passes, then the
    translation is set to 0, which every limit allows). Without fresh obstacle data (input
    `age` above `max_age`, e.g. the scanner went silent) the translation is 0 as well. And
    the side behind the scanner, which its 240 deg field does not see, counts as an obstacle
    in direction -x of {S'} with the radial limit `blind_speed` (0: no driving backwards
    into the unseen; the robot turns first). Without it a robot that turns while it drives
    runs into walls it no longer sees (a test shows it).
    """

    Params = SafetyVelocityParams
    command = Input(None, doc="commanded velocity in {S'}: (vx, vy) or (vx, vy, w)", unit="m/s")
    obstacles = Input(None, doc="obstacle points in {S'} (M, 2), NaN rows unused", unit="m")
    count = Input((), doc="number of valid rows in obstacles")
    age = Input((), default=0.0, doc="age of the obstacle data (transition_laser_data.age)",
                unit="s")
    offset = Input(2, default=(0.0, 0.0), doc="where the commanded point is, relative to the "
                   "robot centre, in {S'} (the tip setpoint while balancing); the distances "
                   "are taken from there", unit="m")
    velocity = Output(like="command", doc="limited command in {S'}", unit="m/s")
    nearest = Output((), finite=False, doc="distance of the nearest obstacle (inf: none)", unit="m")

    def setup(self):
        if self.command.shape not in ((2,), (3,)):
            raise ValueError(f"input 'command' must have shape (2,) or "
                             f"(3,), got {self.command.shape}")
        shape = self.obstacles.shape
        if len(shape) != 2 or shape[1] != 2:
            raise ValueError(f"input 'obstacles' must have shape (M, 2), "
                             f"got {shape}")
        self._rows = shape[0]
        p = self.p
        self._r, self._two_a = p.min_distance, 2.0 * p.max_deceleration
        self._k = p.max_velocity / (p.danger_radius - p.min_distance)
        self._proportional = p.law == "proportional"
        self._blind = p.blind_speed is not None
        self.limited_ticks = 0
        self.stopped_ticks = 0
        self.stale_ticks = 0
        self.min_nearest = math.inf

    def radial_limit(self, s: np.ndarray) -> np.ndarray:
        """Allowed speed towards an obstacle at distance s: (4-9) or (4-10), in [0, (s - r) / dt]."""
        p = self.p
        gap = np.maximum(np.asarray(s, dtype=float) - p.min_distance, 0.0)
        if p.law == "proportional":
            v = p.max_velocity * gap / (p.danger_radius - p.min_distance)
        else:
            v = np.sqrt(2.0 * p.max_deceleration * gap)
        return np.minimum(v, gap / self.dt)

    def step(self, t):
        command = self.command.value
        out = self.velocity.value
        out[...] = command
        n = min(int(self.count.value), self._rows)
        if self.age.value > self.p.max_age:
            out[0] = out[1] = 0.0
            self.stale_ticks += 1
        vx, vy = out.item(0), out.item(1)
        rows = self.obstacles.value[:max(n, 0)].tolist()
        ox, oy = self.offset.value.tolist()
        hypot = math.hypot
        if ox or oy:                           # from the offset point to each tangent line:
            shifted, nearest = [], math.inf    # along its normal, s - o . n
            for x, y in rows:
                s = hypot(x, y)
                if s >= 1e-12:
                    f = 1.0 - (x * ox + y * oy) / (s * s)
                    if f < 1e-9:
                        f = 1e-9               # beyond the line: no approach at all
                    x, y, s = x * f, y * f, s * f
                shifted.append((x, y))
                if s < nearest:
                    nearest = s
            rows = shifted
        else:
            nearest = min([hypot(x, y) for x, y in rows], default=math.inf)
        # shortcut, exact: v(s) grows with s, so if the speed is within the nearest
        # obstacle's limit (and the back side's), no radial part exceeds any limit
        if nearest >= 1e-12:
            self.nearest.value = nearest
            if nearest < self.min_nearest:
                self.min_nearest = nearest
            if (math.hypot(vx, vy) <= self._limit(nearest) and
                    (not self._blind or -vx <= self.p.blind_speed)):
                return
        ux, uy, limit, cosine = [], [], [], []
        if self._blind:                        # the unseen back side acts as an obstacle
            ux.append(-1.0)
            uy.append(0.0)
            limit.append(self.p.blind_speed)
            cosine.append(-vx)
        nearest = math.inf
        for x, y in rows:
            s = math.hypot(x, y)
            nearest = min(nearest, s)
            if s < 1e-12:                      # an obstacle at the centre: no way is free
                out[0] = out[1] = 0.0
                self.nearest.value = self.min_nearest = 0.0
                self.stopped_ticks += 1
                return
            ux.append(x / s)
            uy.append(y / s)
            limit.append(self._limit(s))
            cosine.append((x * vx + y * vy) / s)
        self.nearest.value = nearest
        self.min_nearest = min(self.min_nearest, nearest)
        if not cosine or (vx == 0.0 and vy == 0.0):
            return
        order = sorted(range(len(cosine)), key=cosine.__getitem__, reverse=True)
        limited = False
        for _ in range(self.p.max_passes):
            changed = False
            for i in order:
                excess = vx * ux[i] + vy * uy[i] - limit[i]
                if excess > 1e-12:
                    vx -= excess * ux[i]
                    vy -= excess * uy[i]
                    changed = True
            limited |= changed
            if not changed:
                break
        else:
            if any(vx * ux[i] + vy * uy[i] - limit[i] > 1e-9 for i in order):
                vx = vy = 0.0
                self.stopped_ticks += 1
        self.limited_ticks += limited
        out[0], out[1] = vx, vy

    def _limit(self, s: float) -> float:
        """radial_limit for one distance, in plain floats (per tick); inf for s = inf."""
        if s == math.inf:
            return math.inf
        gap = s - self._r
        if gap <= 0.0:
            return 0.0
        v = self._k * gap if self._proportional else math.sqrt(self._two_a * gap)
        return min(v, gap / self.dt)

    def summary(self):
        return {"limited_ticks": self.limited_ticks, "stopped_ticks": self.stopped_ticks,
                "stale_ticks": self.stale_ticks, "min_nearest_m": self.min_nearest}


# ---- frames (4-11), (4-12) ------------------------------------------------------------

class ScannerFrameParams(BlockParams):
    frame: Literal["L", "G"] = Field("L", description="the other frame: L (robot, (4-11)) or "
                                     "G (global, (4-12); needs input pose)")
    phi_ls: float = Field(PHI_LS, description="phi_LS [rad], angle of {S'} against {L} (4-11)")


class _ScannerFrame(Block):
    """Rotate a planar velocity between {S'} and {L} or {G}; a third component w passes."""

    Params = ScannerFrameParams
    sign = 1.0

    @classmethod
    def ports(cls, params):
        inputs = [PortSpec("u", None, doc="velocity (vx, vy) or (vx, vy, w)", unit="m/s")]
        if params.frame == "G":
            inputs.append(PortSpec("pose", (3,), doc="robot pose in {G}: x, y, phi_GL",
                                   unit="m, m, rad"))
        return inputs, [PortSpec("y", None, like="u", doc="the velocity in the other frame",
                                 unit="m/s")]

    def setup(self):
        if self.u.shape not in ((2,), (3,)):
            raise ValueError(f"input 'u' must have shape (2,) or (3,), "
                             f"got {self.u.shape}")
        self._global = self.p.frame == "G"
        self._c, self._s = math.cos(self.p.phi_ls), math.sin(self.p.phi_ls)

    def step(self, t):
        u, y = self.u.value, self.y.value
        if self._global:
            phi = self.p.phi_ls + self.pose.value.item(2)
            c, s = math.cos(phi), math.sin(phi)
        else:
            c, s = self._c, self._s
        s *= self.sign
        ux, uy = u.item(0), u.item(1)
        y[0] = c * ux + s * uy
        y[1] = -s * ux + c * uy
        if y.shape[0] == 3:
            y[2] = u.item(2)


@register("to_scanner_frame")
class ToScannerFrame(_ScannerFrame):
    """{L} -> {S'}: v' = [[c, s], [-s, c]] v with phi = phi_LS (4-11); {G} -> {S'}: phi =
    phi_LS + phi_GL (4-12)."""

    sign = 1.0


@register("from_scanner_frame")
class FromScannerFrame(_ScannerFrame):
    """{S'} -> {L} or {G}: the transpose of (4-11) / (4-12)."""

    sign = -1.0


class CommandedPointParams(BlockParams):
    phi_ls: float = Field(PHI_LS, description="phi_LS [rad], angle of {S'} against {L} (4-11)")


@register("commanded_point")
class CommandedPoint(Block):
    """Where the commanded point is, relative to the robot centre P, in {S'} (4-12): for
    safety_velocity_desired's `offset`.

    With `select` >= 0.5 (balancing: the command is the tip's velocity, 3.1.1) it is the
    input `point` (the tip setpoint in {G}) minus P = pose (x, y), rotated by
    -(phi_LS + phi_GL) as in to_scanner_frame; otherwise P itself, (0, 0). One block for
    what demux, sum, switch and to_scanner_frame would do (it runs every control tick).
    Timestamp: the newest of the inputs used (`select` only, for P).
    """

    Params = CommandedPointParams
    stamp = "self"        # the inputs it used: `select` alone when it gives P
    pose = Input(3, doc="robot pose in {G}: x, y, phi_GL", unit="m, m, rad")
    point = Input(2, doc="the point in {G}, e.g. the tip setpoint", unit="m")
    select = Input((), doc=">= 0.5: the point; else the robot centre (e.g. balancing)")
    offset = Output(2, doc="the commanded point relative to P, in {S'}", unit="m")

    def step(self, t):
        out = self.offset.value
        if self.select.value >= 0.5:
            x, y, phi = self.pose.value.tolist()
            px, py = self.point.value.tolist()
            phi += self.p.phi_ls
            c, s = math.cos(phi), math.sin(phi)
            dx, dy = px - x, py - y
            out[0] = c * dx + s * dy
            out[1] = -s * dx + c * dy
            self.offset.timestamp = max(self.pose.timestamp, self.point.timestamp,
                                        self.select.timestamp)
        else:
            out[0] = out[1] = 0.0
            self.offset.timestamp = self.select.timestamp
