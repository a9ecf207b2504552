"""The laser's way into the control domain (thesis 4.4.2): `transition_laser_data` (Fig. 71)
carries the obstacles from the laser domain (170 ms) to the control domain and advances them
between scans (4-7, 4-8). The scanner blocks themselves: `laser_scanner` (the device,
blockflow/io/urg/block.py) and `laser_scanner_sim` (blockflow/sim/laser.py).

`transition_laser_data` has no kernel of its own: a transition (its `write` runs in the laser
domain, its buffers are Python objects), it stays a Python call between a compiled domain's
segments. Its per-tick arithmetic is one (`carry_obstacles`), which its step calls compiled.
"""

from __future__ import annotations

import math
import zlib
from typing import Literal

import numpy as np
from pydantic import Field

from ...block import Block, BlockParams, Input, Output, action
from ...compiler.jit import COMPILED, entry_at_start, floats, integers, kernel, to_vector
from ...registry import register
from ...units import Seconds
from .frames import rotation
from .robot import SCANNER_OFFSET

ROW = 5
"""A loaded obstacle's row: px, py, nx, ny, p . n (at the last load, in {S'})."""


@kernel
def record_pose(t, pose, times, poses, ring):
    """The pose at t into the ring of the past ticks (`ring`: next slot, slots filled)."""
    i = ring[0]
    times[i] = t
    poses[3 * i] = pose[0]
    poses[3 * i + 1] = pose[1]
    poses[3 * i + 2] = pose[2]
    size = len(times)
    ring[0] = 0 if i + 1 == size else i + 1
    if ring[1] < size:
        ring[1] = ring[1] + 1


@kernel
def carry_obstacles(vx, vy, w, dt, t, pose, motion, rows, n, tangent, place, record, out,
                    times, poses, ring):
    """One control tick of the obstacles (Fig. 71): the robot's pose (x, y, theta in a fixed
    frame) and the motion since the last load (`motion`: alpha, bx, by of x_now = R(alpha)
    x_loaded + b) advanced by the velocity over dt with the first-order steps of (4-7, 4-8),
    with `record` the pose recorded (`record_pose`), then, with `place`, the n loaded `rows`
    (ROW floats each) moved into `out` (flat x, y pairs): with `tangent` the nearest point
    of each tangent line, else the point itself."""
    if dt > 0.0:
        c, s = rotation(pose[2])
        pose[0] = pose[0] + (c * vx - s * vy) * dt
        pose[1] = pose[1] + (s * vx + c * vy) * dt
        pose[2] = pose[2] + w * dt
        if n:                                  # (4-7), then (4-8): b <- R(-w dt)(b - v dt)
            c, s = rotation(w * dt)
            bx, by = motion[1] - vx * dt, motion[2] - vy * dt
            motion[1] = c * bx + s * by
            motion[2] = -s * bx + c * by
            motion[0] = motion[0] - w * dt      # A <- R(-w dt) A
    if record:
        record_pose(t, pose, times, poses, ring)
    if place and n:
        c, s = rotation(motion[0])
        bx, by = motion[1], motion[2]
        if tangent:                            # the nearest point of each tangent line:
            # (A p0 + b) . (A n0) = p0 . n0 + (A^T b) . n0, at the normal A n0
            ux, uy = c * bx + s * by, -s * bx + c * by
            for k in range(n):
                nx, ny = rows[ROW * k + 2], rows[ROW * k + 3]
                d = rows[ROW * k + 4] + nx * ux + ny * uy
                if d < 1e-9:
                    d = 1e-9                    # never behind: no approach
                out[2 * k] = d * (c * nx - s * ny)
                out[2 * k + 1] = d * (s * nx + c * ny)
        else:                                  # the point itself: A p0 + b
            for k in range(n):
                px, py = rows[ROW * k], rows[ROW * k + 1]
                out[2 * k] = c * px - s * py + bx
                out[2 * k + 1] = s * px + c * py + by


class ObstacleBuffer:
    """One published set of obstacles; never changed after publishing.

    `timestamp` is when the data was measured (ns, in the laser domain's clock), `checksum`
    a CRC-32 over the positions, the count and the timestamp, so a reader can tell a buffer
    that was written while it read.
    """

    __slots__ = ("positions", "count", "timestamp", "sequence", "checksum")

    def __init__(self, positions: np.ndarray, count: int, timestamp: int, sequence: int):
        self.positions = positions
        self.count = count
        self.timestamp = timestamp
        self.sequence = sequence
        self.checksum = self.compute_checksum()

    def compute_checksum(self) -> int:
        crc = zlib.crc32(self.positions.tobytes())
        return zlib.crc32(np.array([self.count, self.timestamp, self.sequence],
                                   dtype=np.int64).tobytes(), crc)

    def intact(self) -> bool:
        return self.compute_checksum() == self.checksum


class TransitionParams(BlockParams):
    scan_latency: Seconds = Field(0.17, ge=0, description="[s] age of a scan at the timestamp "
                                  "of input 'detected': measuring and sending take ~150-185 ms "
                                  "on the URG-04LX (4.4.1.2)")
    history: Seconds = Field(1.0, gt=0, description="[s] how far back the robot's motion is "
                             "kept to advance a scan from its measuring time")
    obstacle_model: Literal["tangent", "point"] = Field(
        "tangent", description="what an important point stands for between scans: its tangent "
        "line (output: the line's nearest point) or the point itself (the thesis)")
    keep_unseen: bool = Field(True, description="keep the obstacles a new scan could not see "
                              "(outside its field of view) instead of forgetting them")
    field_of_view: float = Field(math.radians(240), gt=0, le=2 * math.pi,
                                 description="[rad] the scanner's field, centred on x of {S}")
    memory_radius: float = Field(1.5, gt=0, description="[m] unseen obstacles farther than "
                                 "this from the centre are forgotten")
    scanner_offset: tuple[float, float] = Field(SCANNER_OFFSET, description="^S'P_OS [m] (4-6)")


@register("transition_laser_data")
class TransitionLaserData(Block):
    """Obstacles across two time domains, advanced by the robot's motion (Fig. 71, (4-7, 4-8)).

    Double buffering: `write(t)` runs in the SOURCE (laser) domain each laser tick: it copies
    the inputs 'detected'/'detected_count' into a fresh buffer that no one else sees, and
    publishes it by one reference assignment (atomic in Python), with a checksum. `step(t)`
    runs in the block's own (control) domain: it takes the published reference once, verifies
    the checksum (a mismatch is counted and the buffer skipped), and so never reads a buffer
    while it is written. Between scans it advances its copy of the obstacles each tick by the
    robot's motion in {S'}: P = R(-w dt) (P - v dt) (4-7, 4-8), dt from the tick times. A new
    scan was measured `scan_latency` before its timestamp; it is carried forward from then to
    now by the robot's motion over that time, taken from a record of the past ticks.

    Obstacle model (deviation from the thesis, param `obstacle_model`): collision_detection
    dropped every point behind the tangent of a kept point, so what a kept point p stands for
    is its tangent line (normal n = p / |p| at the scan, turned with the robot). With
    `tangent` the output is the line's nearest point (p . n) n, so that sliding along a wall
    keeps the wall's distance; with `point` it is p itself, whose distance grows as the robot
    slides past it while the real wall stays as near: between two scans the robot creeps
    towards the wall, and in the turned-box scenario came within 0.12 m of it (r = 0.4 m).

    Unseen obstacles (addition, param `keep_unseen`): a scan says nothing about what lies
    outside its 240 deg field, so obstacles of the old set that the new scan could not see
    (tested from the pose at which it was measured) are kept after its own, up to
    memory_radius. Without this a robot that turns while it drives forgets the wall that
    just left the field of view and slides into it.
    """

    transition = True
    stamp = "self"        # the newer of velocity's and the taken scan's (laser domain) stamps
    source_inputs = ("detected", "detected_count")
    """The inputs that live in the source (laser) domain; `write` reads them."""

    Params = TransitionParams
    detected = Input(None, doc="obstacles from collision_detection in {S'} (M, 2), NaN rows "
                     "unused; laser domain", unit="m")
    detected_count = Input((), doc="valid rows of detected; laser domain")
    velocity = Input(3, doc="actual robot velocity in {S'}: vx, vy, w; control domain",
                     unit="m/s, m/s, rad/s")
    obstacles = Output(like="detected", finite=False, doc="obstacles now, in {S'}", unit="m")
    count = Output((), doc="valid rows of obstacles")
    age = Output((), finite=False, doc="time since the obstacles were measured (inf: no scan yet)", unit="s")

    def setup(self):
        shape = self.detected.shape
        if len(shape) != 2 or shape[1] != 2:
            raise ValueError(f"input 'detected' must have shape (M, 2), got {shape}")
        self._rows = shape[0]
        self._latency_ns = int(round(self.p.scan_latency * 1e9))
        self._tangent = self.p.obstacle_model == "tangent"
        self._unwritten = int(self.detected.timestamp)
        self._history_len = max(4, int(math.ceil(self.p.history / self.dt)) + 2)
        self.reset()
        self._compile_kernel = entry_at_start(
            self, "_carry", carry_obstacles, 0.0, 0.0, 0.0, 0.0, 0, self._pose, self._motion,
            self._rows_loaded, 0, True, True, True, _flat_view(np.zeros(2)), self._times,
            self._poses, self._ring)

    def start(self):
        self._compile_kernel()          # its compiled kernel now, not in the first tick

    @action
    def reset(self):
        """Forget all obstacles and the recorded motion (the age is inf until the next scan)."""
        self._published: ObstacleBuffer | None = None
        self._taken: ObstacleBuffer | None = None
        self._sequence = 0
        # the obstacles as loaded, rows px, py, nx, ny in {S'} at the last load, and the
        # motion since then as one transform x_now = A x_loaded + b (A = R(alpha)), to
        # which each tick's step (4-7, 4-8) is composed: cheaper than moving every point
        self._loaded = np.full((self._rows, 4), np.nan)
        self._rows_loaded = to_vector([0.0] * (ROW * self._rows))
        """The loaded obstacles' rows for `carry_obstacles`."""
        self._motion = to_vector([0.0, 0.0, 0.0])     # alpha, bx, by
        self._n = 0
        self._shown = self._rows
        self._out_array = self._out_flat = None
        self._measured = None                  # ns, when the current obstacles were measured
        self._last_t = None
        # the robot's pose, integrated from 'velocity' in a fixed frame, tick by tick, with
        # the same first-order steps as (4-7, 4-8); a ring of the past ticks' (t; x, y, theta)
        self._pose = to_vector([0.0, 0.0, 0.0])
        self._times = integers([0] * self._history_len)
        self._poses = to_vector([0.0] * (3 * self._history_len))
        self._ring = integers([0, 0])
        self.buffers_written = 0
        self.buffers_used = 0
        self.unseen_kept = 0
        self.checksum_mismatches = 0
        self.too_old = 0
        self.obstacles.value[:] = np.nan
        self.count.value = 0.0
        self.age.value = math.inf

    # ---- source (laser) domain ------------------------------------------------------
    def write(self, t: int) -> None:
        """Publish the inputs as a new buffer. Runs in the source domain, each source tick;
        a scan already published (same timestamp) is not published again, nor the input's
        initial value, before the laser side produced anything (the age stays inf, so that
        safety_velocity_desired does not drive blind)."""
        stamp = int(self.detected.timestamp)
        if stamp == self._unwritten or (self._published is not None and
                                        self._published.timestamp == stamp - self._latency_ns):
            return
        positions = np.array(self.detected.value, dtype=float, copy=True)
        count = max(0, min(int(self.detected_count.value), self._rows))
        positions.flags.writeable = False
        self._sequence += 1
        buffer = ObstacleBuffer(positions, count, stamp - self._latency_ns, self._sequence)
        self._published = buffer               # the one publishing assignment
        self.buffers_written += 1

    # ---- destination (control) domain -----------------------------------------------
    def step(self, t: int) -> None:
        vx, vy, w = self.velocity.value.tolist()
        dt = 0.0 if self._last_t is None else (t - self._last_t) * 1e-9
        self._last_t = t
        out = self.obstacles.value
        if out is not self._out_array:         # a flat view for the kernel's writes
            self._out_array = out
            self._out_flat = _flat_view(out)
        buffer = self._published               # the one reading of the reference
        fresh = buffer is not None and buffer is not self._taken
        self._carry(vx, vy, w, dt, t, self._pose, self._motion, self._rows_loaded, self._n,
                    self._tangent, not fresh, True, self._out_flat, self._times, self._poses,
                    self._ring)
        if fresh:
            self._taken = buffer
            if not buffer.intact():
                self.checksum_mismatches += 1
            else:
                self._load(buffer)
        n = self._n
        if n < self._shown:
            out[n:self._shown] = np.nan
        self._shown = n
        if fresh:                              # the obstacles as loaded (or as they were)
            self._carry(vx, vy, w, 0.0, t, self._pose, self._motion, self._rows_loaded, n,
                        self._tangent, True, False, self._out_flat, self._times, self._poses,
                        self._ring)
        self.count.value = float(n)
        self.age.value = math.inf if self._measured is None else (t - self._measured) * 1e-9
        stamp = self.velocity.timestamp
        if self._taken is not None:
            stamp = max(stamp, self._taken.timestamp + self._latency_ns)
        self.obstacles.timestamp = self.count.timestamp = self.age.timestamp = stamp

    def _load(self, buffer: ObstacleBuffer) -> None:
        """Take a new scan and carry it from its measuring time to now."""
        n = buffer.count
        points = np.array(buffer.positions[:n], dtype=float)
        normals = points / np.hypot(points[:, 0], points[:, 1])[:, None]
        then = self._pose_at(buffer.timestamp)
        now = floats(self._pose)
        if then is not None and n:
            points = relative_motion(points, then, now)
            normals = relative_motion(normals, (0.0, 0.0, then[2]), (0.0, 0.0, now[2]))
        kept = self._unseen(then) if self.p.keep_unseen else self._loaded[:0]
        kept = kept[:self._rows - n]
        state = self._loaded
        state[:] = np.nan
        state[:n, :2] = points
        state[:n, 2:] = normals
        state[n:n + len(kept)] = kept
        self._n = n + len(kept)
        rows = self._rows_loaded
        for k, (px, py, nx, ny) in enumerate(state[:self._n].tolist()):
            rows[ROW * k:ROW * k + ROW] = (px, py, nx, ny, px * nx + py * ny)
        self._motion[:] = (0.0, 0.0, 0.0)
        self.unseen_kept = len(kept)
        self._measured = buffer.timestamp
        self.buffers_used += 1

    def _unseen(self, then) -> np.ndarray:
        """Rows of the current obstacles that the scan measured at pose `then` could not see
        (outside its field of view) and that are within memory_radius, nearest first."""
        state = self._current()
        if not len(state):
            return state
        seen_from = (state[:, :2] if then is None
                     else relative_motion(state[:, :2], floats(self._pose), then))
        sx = seen_from[:, 0] - self.p.scanner_offset[0]
        sy = seen_from[:, 1] - self.p.scanner_offset[1]
        outside = np.abs(np.arctan2(sy, sx)) > self.p.field_of_view / 2
        dist = np.hypot(state[:, 0], state[:, 1])
        rows = state[outside & (dist < self.p.memory_radius)]
        return rows[np.argsort(np.hypot(rows[:, 0], rows[:, 1]), kind="stable")].copy()

    def _current(self) -> np.ndarray:
        """The obstacles now: rows px, py, nx, ny in {S'} (the loaded ones moved by A, b)."""
        n = self._n
        alpha, bx, by = floats(self._motion)
        c, s = math.cos(alpha), math.sin(alpha)
        rt = np.array([[c, s], [-s, c]])
        state = np.empty((n, 4))
        np.matmul(self._loaded[:n, :2], rt, out=state[:, :2])
        state[:, 0] += bx
        state[:, 1] += by
        np.matmul(self._loaded[:n, 2:], rt, out=state[:, 2:])
        return state

    def _pose_at(self, t: int):
        """The recorded pose at time t (linear between ticks; the oldest if t is older)."""
        i, n = (int(v) for v in self._ring)
        if n == 0:
            return None
        order = np.arange(i - n, i) % self._history_len       # oldest first
        times = np.asarray(self._times)[order]
        poses = np.asarray(self._poses).reshape(-1, 3)

        def pose(k: int) -> list[float]:           # (two of the ring's ~500, not all)
            return poses[order[k]].tolist()

        if t >= times[-1]:
            return pose(-1)
        if t <= times[0]:
            if t < times[0] and n == self._history_len:
                self.too_old += 1
            return pose(0)
        k = int(np.searchsorted(times, t, side="left"))
        t0, t1 = int(times[k - 1]), int(times[k])
        a = (t - t0) / (t1 - t0)
        return [(1 - a) * u + a * v for u, v in zip(pose(k - 1), pose(k))]

    def summary(self):
        return {"buffers_written": self.buffers_written, "buffers_used": self.buffers_used,
                "checksum_mismatches": self.checksum_mismatches, "scans_too_old": self.too_old}


def _flat_view(out: np.ndarray):
    """`out`'s elements in one dimension, written through: an array for the compiled kernel
    (raises if `out` is not contiguous), a memoryview for the Python one (fast item writes)."""
    if COMPILED:
        flat = out.view()
        flat.shape = (-1,)
        return flat
    return memoryview(out).cast("B").cast("d")


def relative_motion(points: np.ndarray, then, now) -> np.ndarray:
    """Points seen from pose `then` (x, y, theta in a fixed frame), seen from pose `now`."""
    x0, y0, th0 = then
    x1, y1, th1 = now
    c0, s0 = math.cos(th0), math.sin(th0)
    wx = x0 + c0 * points[:, 0] - s0 * points[:, 1] - x1
    wy = y0 + s0 * points[:, 0] + c0 * points[:, 1] - y1
    c1, s1 = math.cos(th1), math.sin(th1)
    out = np.empty((len(points), 2))
    out[:, 0] = c1 * wx + s1 * wy
    out[:, 1] = -s1 * wx + c1 * wy
    return out
