"""One decoded URG scan: steps, angles, ranges and error codes.

Angles: step s → (s − AFRT) · 2π/ARES rad, 0 = the sensor's front, counter-clockwise positive
(AFRT = 384, ARES = 1024 on the URG-04LX, taken from the PP reply). A clustered value is given
the angle of its group's centre. Values below 20 are error codes [S-12]: `ranges_m` is NaN
there and `error_codes` holds the code (−1 where the value is a distance).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scip import ERROR_CODE_LIMIT


@dataclass(frozen=True, eq=False)
class Scan:
    """One complete scan. Arrays are read-only.

    host_time_ns: clock reading when the scan's last byte arrived. device_time_ms: the
    device's 24-bit ms timer at step 0 of the scan. steps: the (centre) step of each value;
    angles: rad, 0 = front, CCW positive; ranges_m: m, NaN for error codes; error_codes: the
    code (0..19) where the value is not a distance, else −1; raw: decoded values (mm or code).
    """

    host_time_ns: int
    device_time_ms: int
    steps: np.ndarray
    angles: np.ndarray
    ranges_m: np.ndarray
    error_codes: np.ndarray
    raw: np.ndarray
    start: int
    end: int
    cluster: int
    seq: int = 0

    @property
    def valid(self) -> np.ndarray:
        return self.error_codes < 0

    def __len__(self) -> int:
        return len(self.raw)


_GEOMETRY: dict[tuple, tuple[np.ndarray, np.ndarray]] = {}


def _geometry(count: int, start: int, end: int, n: int, front: int,
              resolution: int) -> tuple[np.ndarray, np.ndarray]:
    """(steps, angles) of `count` values from `start` grouped by n: read-only, and shared by
    the scans of one request (the same numbers for each; computed once)."""
    key = (count, start, end, n, front, resolution)
    found = _GEOMETRY.get(key)
    if found is None:
        first = start + n * np.arange(count)
        size = np.minimum(n, end - first + 1).clip(min=1)
        steps = first + (size - 1) / 2.0
        angles = (steps - front) * (2.0 * math.pi / resolution)
        for a in (steps, angles):
            a.setflags(write=False)
        if len(_GEOMETRY) > 64:
            _GEOMETRY.clear()
        found = _GEOMETRY[key] = (steps, angles)
    return found


def make_scan(raw: np.ndarray, *, start: int, end: int, cluster: int, host_time_ns: int,
              device_time_ms: int, front: int = 384, resolution: int = 1024,
              seq: int = 0) -> Scan:
    """Build a Scan from decoded values of steps start..end grouped by `cluster`."""
    n = max(int(cluster), 1)
    raw = np.asarray(raw, dtype=np.int64)
    steps, angles = _geometry(len(raw), start, end, n, front, resolution)
    err = raw < ERROR_CODE_LIMIT
    ranges = np.where(err, np.nan, raw / 1000.0)
    codes = np.where(err, raw, -1).astype(np.int16)
    for a in (ranges, codes, raw):
        a.setflags(write=False)
    return Scan(host_time_ns, int(device_time_ms), steps, angles, ranges, codes, raw,
                int(start), int(end), n, seq)
