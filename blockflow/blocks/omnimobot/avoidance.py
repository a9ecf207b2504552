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

Kernels (`blockflow.compiler`): each block's tick is one module-level `@kernel` below, which
its Python step calls too (`detect_obstacles`, `limit_velocity`, `rotate`, `rotate_by_pose`,
`commanded_offset`); both paths give the same bits (`hypot`: CPython's algorithm compiled).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from pydantic import Field, field_validator

from ...block import Block, BlockParams, Input, Output, PortSpec
from ...compiler.contract import Kernel
from ...compiler.jit import compiled_as, kernel, vector
from ...compiler.maths import hypot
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


def select_important(points: np.ndarray, radius: float, tolerance: float = 0.0) -> list[int]:
    """Indices of the important points (4.4.1.1), nearest first (`important_points`)."""
    chosen = np.empty(len(points), dtype=np.int64)
    return chosen[:important_points(points, radius, tolerance, chosen)].tolist()


FLOAT_MAX = 1.7976931348623157e308
"""The largest float: the run's limit when the nearest distance + tolerance overflows."""


@kernel
def important_points(points, radius, tolerance, chosen):
    """The important points (4.4.1.1), nearest first, into `chosen`; returns their number.

    `points` (N, 2) in the test frame and in scan order, NaN rows ignored. A point is kept if
    it is nearer than `radius` and lies more than `tolerance` in front of the tangent of
    every point chosen before it. Of the unbroken run of neighbouring rays around the nearest
    point that are at most `tolerance` farther, the one nearest to the run's middle direction
    (that of the mean of its two ends) is taken: on a wall, whose distances near the foot
    point differ by less than the sensor's resolution or noise, the plain nearest is off to
    one side, and its tilted tangent would push the robot sideways along the wall.

    The candidates are kept as their distances, inf for a point no longer (or never) one,
    so that one argmin finds the nearest and one comparison a run's neighbour.
    """
    x, y = points[:, 0], points[:, 1]
    dist = np.hypot(x, y)
    left = np.where(dist < radius, dist, np.inf)     # NaN: inf
    k = 0
    last = len(dist) - 1
    while last >= 0:
        nearest = left.argmin()                      # the first of equal ones
        if left[nearest] == np.inf:
            break
        limit = min(left[nearest] + tolerance, FLOAT_MAX)   # finite: inf is no candidate
        low = high = nearest
        while low > 0 and left[low - 1] <= limit:
            low -= 1
        while high < last and left[high + 1] <= limit:
            high += 1
        if high > low:                     # the ray nearest to the run's middle direction
            mx, my = x[low] + x[high], y[low] + y[high]
            cosine = (x[low:high + 1] * mx + y[low:high + 1] * my) / dist[low:high + 1]
            i = low + cosine.argmax()
        else:
            i = nearest
        chosen[k] = i
        k += 1
        left[i] = np.inf
        d = dist[i]
        if d <= 1e-12:
            continue                       # a point at the origin has no tangent
        along = x * (x[i] / d) + y * (y[i] / d)
        left = np.where(along < d - tolerance, left, np.inf)
    return k


@kernel
def detect_obstacles(offset, radius, tolerance, dropped, ranges, angles, obstacles):
    """collision_detection's tick (4-2)..(4-6): the scan's points in {S'}, the important ones
    (`important_points`) pulled in by the tolerance into `obstacles` (NaN rows unused), those
    beyond its rows counted in `dropped[0]`; returns their number."""
    points = np.empty((ranges.shape[0], 2))
    np.multiply(ranges, np.cos(angles), points[:, 0])
    np.multiply(ranges, np.sin(angles), points[:, 1])
    points += offset
    chosen = np.empty(ranges.shape[0], dtype=np.int64)
    found = important_points(points, radius, tolerance, chosen)
    n = min(found, obstacles.shape[0])
    dropped[0] += found - n
    obstacles[:] = np.nan
    if n:
        kept = points[chosen[:n]]
        if tolerance != 0.0:                   # pull in by the tolerance (see the block)
            dist = np.hypot(kept[:, 0], kept[:, 1])
            kept *= (np.maximum(dist - tolerance, 0.0) / dist).reshape((n, 1))
        obstacles[:n] = kept
    return float(n)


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
        self._dropped = [0]
        """Important points beyond max_obstacles, summed over the run."""

    kernels = {"step": Kernel(detect_obstacles, "_offset, p.danger_radius, p.tangent_tolerance, "
                              "_dropped, ranges, angles, obstacles -> count")}

    @property
    def dropped(self) -> int:
        return int(self._dropped[0])

    def summary(self):
        return {"dropped_obstacles": self.dropped}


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


@kernel
def radial_speed(s, r, k, two_a, proportional, dt):
    """Allowed speed towards an obstacle at distance s: proportional k (s - r) (4-9), k =
    V_max / (R - r), or braking sqrt(2 a_max (s - r)) (4-10); in [0, (s - r) / dt]; inf for
    s = inf."""
    if s == math.inf:
        return math.inf
    gap = s - r
    if gap <= 0.0:
        return 0.0
    v = k * gap if proportional else math.sqrt(two_a * gap)
    w = gap / dt
    return w if w < v else v


@kernel
def obstacle_rows(count, rows):
    """How many rows of an obstacle list of `rows` rows are valid: `count`, in [0, rows]
    (a NaN count: none)."""
    if count >= rows:
        return rows
    if count >= 1.0:
        return int(count)
    return 0


@kernel
def _descending_insertion(keys, m):
    """`descending` compiled: insertion sort (m is small), stable."""
    order = list(range(m))
    for a in range(1, m):
        i = order[a]
        b = a - 1
        while b >= 0 and keys[order[b]] < keys[i]:
            order[b + 1] = order[b]
            b -= 1
        order[b + 1] = i
    return order


@compiled_as(_descending_insertion)
def descending(keys, m):
    """The indices 0 .. m-1 by keys[i], largest first, equal keys in their order (keys
    without NaN: with them the two forms may differ)."""
    return sorted(range(m), key=keys.__getitem__, reverse=True)


@kernel
def limit_velocity(r, k, two_a, proportional, dt, max_age, blind, blind_speed, max_passes,
                   counts, min_nearest, command, obstacles, count, age, offset, velocity):
    """safety_velocity_desired's tick (4.4.1.3, see the block): `command` limited into
    `velocity`; returns the distance of the nearest obstacle. `obstacles`: its first
    `count` rows are taken; `counts`: ticks limited, stopped, stale; `min_nearest[0]`: the
    smallest distance so far."""
    out = velocity
    for i in range(len(command)):
        out[i] = command[i]
    n = obstacle_rows(count, len(obstacles))
    vx, vy = command[0], command[1]
    if age > max_age:                          # no fresh obstacle data: no translation
        out[0] = out[1] = vx = vy = 0.0
        counts[2] += 1
    ox, oy = offset[0], offset[1]
    shifted = ox != 0.0 or oy != 0.0
    ds = vector(n)                             # the distances (not shifted)
    xs = ys = ds                               # the shifted points
    nearest = math.inf
    if shifted:                                # from the offset point to each tangent line:
        xs, ys = vector(n), vector(n)          # along its normal, s - o . n
        for i in range(n):
            x, y = obstacles[i][0], obstacles[i][1]
            s = hypot(x, y)
            if s >= 1e-12:
                f = 1.0 - (x * ox + y * oy) / (s * s)
                if f < 1e-9:
                    f = 1e-9                   # beyond the line: no approach at all
                x, y, s = x * f, y * f, s * f
            xs[i], ys[i] = x, y
            if s < nearest:
                nearest = s
    else:
        for i in range(n):
            s = ds[i] = hypot(obstacles[i][0], obstacles[i][1])
            if i == 0 or s < nearest:          # as min(): a NaN first stays
                nearest = s
    # shortcut, exact: v(s) grows with s, so if the speed is within the nearest
    # obstacle's limit (and the back side's), no radial part exceeds any limit
    if nearest >= 1e-12:
        if nearest < min_nearest[0]:
            min_nearest[0] = nearest
        if (hypot(vx, vy) <= radial_speed(nearest, r, k, two_a, proportional, dt) and
                (not blind or -vx <= blind_speed)):
            return nearest
    m = n + 1 if blind else n
    ux, uy, limit, cosine = vector(m), vector(m), vector(m), vector(m)
    j = 0
    if blind:                                  # the unseen back side acts as an obstacle
        ux[0], uy[0], limit[0] = -1.0, 0.0, blind_speed
        cosine[0] = -vx if vx == vx else -math.inf
        j = 1
    nearest = math.inf
    for i in range(n):
        if shifted:
            x, y = xs[i], ys[i]
            s = hypot(x, y)
        else:
            x, y, s = obstacles[i][0], obstacles[i][1], ds[i]
        if s < nearest:
            nearest = s
        if s < 1e-12:                          # an obstacle at the centre: no way is free
            out[0] = out[1] = 0.0
            min_nearest[0] = 0.0
            counts[1] += 1
            return 0.0
        ux[j], uy[j] = x / s, y / s
        limit[j] = radial_speed(s, r, k, two_a, proportional, dt)
        c = (x * vx + y * vy) / s
        cosine[j] = c if c == c else -math.inf     # a NaN (which never acts): last
        j += 1
    if nearest < min_nearest[0]:
        min_nearest[0] = nearest
    if m == 0 or (vx == 0.0 and vy == 0.0):
        return nearest
    order = descending(cosine, m)
    limited = False
    stuck = True
    for _ in range(max_passes):
        changed = False
        for i in order:
            excess = vx * ux[i] + vy * uy[i] - limit[i]
            if excess > 1e-12:
                vx -= excess * ux[i]
                vy -= excess * uy[i]
                changed = True
        limited = limited or changed
        if not changed:
            stuck = False
            break
    if stuck:                                  # passes used up: stop if a limit is exceeded
        for i in order:
            if vx * ux[i] + vy * uy[i] - limit[i] > 1e-9:
                vx = vy = 0.0
                counts[1] += 1
                break
    if limited:
        counts[0] += 1
    out[0], out[1] = vx, vy
    return nearest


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
        self._blind_speed = 0.0 if p.blind_speed is None else p.blind_speed
        self._counts = [0, 0, 0]
        """Ticks limited, stopped, with stale obstacle data."""
        self._min_nearest = [math.inf]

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
        """`limit_velocity`, given Python lists (numpy's per-element cost): the valid rows only."""
        rows = self.obstacles.value
        rows = rows[:obstacle_rows(self.count.value, len(rows))].tolist()
        self.nearest.value = limit_velocity(
            self._r, self._k, self._two_a, self._proportional, self.dt, self.p.max_age,
            self._blind, self._blind_speed, self.p.max_passes, self._counts, self._min_nearest,
            self.command.value.tolist(), rows, self.count.value, self.age.value,
            self.offset.value.tolist(), self.velocity.value)

    kernels = {"step": Kernel(limit_velocity, "_r, _k, _two_a, _proportional, dt, p.max_age, "
                              "_blind, _blind_speed, p.max_passes, _counts, _min_nearest, "
                              "command, obstacles, count, age, offset, velocity -> nearest")}

    @property
    def limited_ticks(self) -> int:
        return int(self._counts[0])

    @property
    def stopped_ticks(self) -> int:
        return int(self._counts[1])

    @property
    def stale_ticks(self) -> int:
        return int(self._counts[2])

    @property
    def min_nearest(self) -> float:
        return float(self._min_nearest[0])

    def summary(self):
        return {"limited_ticks": self.limited_ticks, "stopped_ticks": self.stopped_ticks,
                "stale_ticks": self.stale_ticks, "min_nearest_m": self.min_nearest}


# ---- frames (4-11), (4-12) ------------------------------------------------------------

class ScannerFrameParams(BlockParams):
    frame: Literal["L", "G"] = Field("L", description="the other frame: L (robot, (4-11)) or "
                                     "G (global, (4-12); needs input pose)")
    phi_ls: float = Field(PHI_LS, description="phi_LS [rad], angle of {S'} against {L} (4-11)")


@kernel
def rotate(c, s, u, y):
    """y = [[c, s], [-s, c]] u (4-11); a third component (w) passes."""
    ux, uy = u[0], u[1]
    y[0] = c * ux + s * uy
    y[1] = -s * ux + c * uy
    if len(y) == 3:
        y[2] = u[2]


@kernel
def rotate_by_pose(phi_ls, sign, u, pose, y):
    """`rotate` by phi = phi_LS + phi_GL (4-12) (sign -1: the transpose)."""
    phi = phi_ls + pose[2]
    if abs(phi) == math.inf:
        phi = math.nan                         # NaN on both paths (math.cos raises in Python)
    rotate(math.cos(phi), sign * math.sin(phi), u, y)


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
        self._c, self._s = math.cos(self.p.phi_ls), self.sign * math.sin(self.p.phi_ls)
        self.kernels = {"step": Kernel(rotate_by_pose, "p.phi_ls, sign, u, pose, y")
                        if self._global else Kernel(rotate, "_c, _s, u, y")}

    def step(self, t):
        """The kernel, given Python lists (numpy's per-element cost)."""
        if self._global:
            rotate_by_pose(self.p.phi_ls, self.sign, self.u.value.tolist(),
                           self.pose.value.tolist(), self.y.value)
        else:
            rotate(self._c, self._s, self.u.value.tolist(), self.y.value)


@register("to_scanner_frame")
class ToScannerFrame(_ScannerFrame):
    """{L} -> {S'}: v' = [[c, s], [-s, c]] v with phi = phi_LS (4-11); {G} -> {S'}: phi =
    phi_LS + phi_GL (4-12)."""

    sign = 1.0


@register("from_scanner_frame")
class FromScannerFrame(_ScannerFrame):
    """{S'} -> {L} or {G}: the transpose of (4-11) / (4-12)."""

    sign = -1.0


@kernel
def commanded_offset(phi_ls, pose, point, select, pose_stamp, point_stamp, select_stamp,
                     offset):
    """commanded_point's tick into `offset`; returns its timestamp (the inputs used)."""
    if select >= 0.5:
        phi = pose[2] + phi_ls
        if abs(phi) == math.inf:
            phi = math.nan                     # NaN on both paths (math.cos raises in Python)
        c, s = math.cos(phi), math.sin(phi)
        dx, dy = point[0] - pose[0], point[1] - pose[1]
        offset[0] = c * dx + s * dy
        offset[1] = -s * dx + c * dy
        return max(pose_stamp, point_stamp, select_stamp)
    offset[0] = offset[1] = 0.0
    return select_stamp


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

    kernels = {"step": Kernel(commanded_offset, "p.phi_ls, pose, point, select, @pose, @point, "
                              "@select, offset -> @offset")}

    def step(self, t):
        """The kernel, given Python lists (numpy's per-element cost)."""
        self.offset.timestamp = commanded_offset(
            self.p.phi_ls, self.pose.value.tolist(), self.point.value.tolist(),
            self.select.value, self.pose.timestamp, self.point.timestamp,
            self.select.timestamp, self.offset.value)
