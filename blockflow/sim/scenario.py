"""Scoring a balancing run on the simulated robot (thesis 3.2): the figures a person reads,
and a sweep compares.

`scenario` watches the true signals of the simulation (not the controller's estimates): the
tip setpoint, the robot's true pose, the rod's tip relative to the base and its true angles.
It outputs the true tip in {G} (2-60) and the tip error. Its figures are named metrics
(METRICS: name, unit, meaning), one flat dict of name → float or str: `Scenario.metrics()`
for one block, `metrics(blocks)` for every scenario block of a run, keyed
`BLOCK.NAME` (`scenario.rms_tip_error_square_m`). The run summary (`summary()`), a JSON
summary and `blockflow sweep` all read that dict; a figure that does not apply is nan (a
float) or says why (a str), so every run of a graph has the same columns.

Under the safety levels the robot first homes and is approved; balancing starts when the rod
is put on, and the controller's {G} starts there: the levels reset the tip setpoint and move
the odometry's origin to the base (its heading, `heading`, stays). `start` is that time: the
figures count from it, and the true positions are taken in that {G}: relative to the base's
true position then, with its axes where the controller's heading puts them (without
`start`: from the first tick, positions as the plant gives them).
"""

from __future__ import annotations

import math

from pydantic import Field, field_validator

from ..block import Block, BlockParams, Input, Output, action
from ..blocks.core.sources import elapsed
from ..compiler.contract import Kernel
from ..compiler.jit import integers, kernel, to_vector
from ..compiler.maths import hypot
from ..registry import register
from ..units import Seconds, to_ns
from .pendulum_plant import Disturbance

NAN = float("nan")

# the recovery's outcome (metric `recovery`)
RECOVERED, NOT_RECOVERED, NO_EXCURSION = "recovered", "not recovered", "no excursion"
AFTER_THE_RUN, NO_DISTURBANCE = "after the end of the run", "no disturbance"
TOO_SOON = "the run ended too soon"
"""The run ended less than `hold` after the disturbance, or while |phi| had been calm for
less than `hold`: recovery could not be judged."""
STAYED_UP, FELL = "stayed up", "fell"

METRICS: dict[str, tuple[str, str]] = {
    # name: (unit, meaning); PHASE stands for each declared phase's name
    "start_s": ("s", "the start of the figures (`start`; else the first tick)"),
    "duration_s": ("s", "from the start to the last tick"),
    "max_tip_error_m": ("m", "max |tip_ref - tip| from the start"),
    "rms_tip_error_m": ("m", "RMS |tip_ref - tip| from the start"),
    "max_tip_error_PHASE_m": ("m", "max |tip error| in the phase (nan: no tick in it)"),
    "rms_tip_error_PHASE_m": ("m", "RMS |tip error| in the phase (nan: no tick in it)"),
    "max_phi_rad": ("rad", "max |phi| (either axis) of the true rod"),
    "rms_phi_rad": ("rad", "RMS of max(|phi_x|, |phi_y|)"),
    "max_phi_fraction": ("1", "max |phi| / fall angle: the margin to a fall is 1 minus it"),
    "max_excursion_m": ("m", "the base's largest distance from its start position"),
    "disturbance_s": ("s", "the disturbance's start (nan: none)"),
    "peak_phi_after_disturbance_rad": ("rad", "max |phi| from the disturbance on (nan: none "
                                              "or after the run)"),
    "recovery": ("", f"{RECOVERED}, {NOT_RECOVERED}, {NO_EXCURSION} (|phi| never reached "
                     f"`excursion`), {TOO_SOON} (less than `hold` after the disturbance, or "
                     f"calm for less than `hold` at the end), "
                     f"{AFTER_THE_RUN} or {NO_DISTURBANCE}"),
    "recovery_time_s": ("s", "from the disturbance to the start of the calm stretch (nan: "
                             "not recovered)"),
    "rod": ("", f"{STAYED_UP} or {FELL}"),
    "time_to_fall_s": ("s", "from the start to the fall (nan: stayed up)"),
}
"""The scenario's figures: name → (unit, meaning). The unit ends the name."""
FINITE = ("duration_s", "rms_tip_error_m", "rms_phi_rad", "max_excursion_m")
"""Figures that are finite in every run that computed finite values (sums over every tick:
a nan or inf anywhere stays in them); the others may be nan where they do not apply."""


# the figures' state: floats (`f`) and times (`i`, ns; NONE: not yet)
(MAX_ERR, SUM_ERR2, MAX_PHI, SUM_PHI2, MAX_EXCURSION, ORIGIN_X, ORIGIN_Y, OX, OY, COS, SIN,
 PEAK_AFTER) = range(12)
TICKS, T_FIRST, T_LAST, EXCURSION_AT, BELOW_SINCE, RECOVERED_AT, FALLEN_AT, PHASE = range(8)
NONE = -(1 << 62)
@kernel
def scenario_tick(t, pose, heading, rod_tip, tip_ref, phi, fallen, pose_stamp, rod_tip_stamp,
                  tip_ref_stamp, f, i, phase_ticks, phase_max, phase_sum2, bounds, start,
                  relative, disturbance, hold, excursion, threshold, tip):
    """One tick of `Scenario` (its doc): the true tip and its error; from `start` on the
    figures. Returns (tip_error, its stamp, tip's stamp)."""
    if i[T_FIRST] == NONE and t >= start:
        f[ORIGIN_X], f[ORIGIN_Y], i[T_FIRST] = pose[0], pose[1], t
        if relative:
            f[OX], f[OY] = f[ORIGIN_X], f[ORIGIN_Y]
            a = (pose[2] if len(pose) > 2 else 0.0) - heading
            f[COS], f[SIN] = math.cos(a), math.sin(a)
    ox, oy = f[OX], f[OY]
    dx, dy = pose[0] - ox, pose[1] - oy
    c, s = f[COS], f[SIN]
    x, y = c * dx + s * dy, c * dy - s * dx                   # R(-a) (pose - origin)
    rx, ry = rod_tip[0], rod_tip[1]
    tx, ty = x + c * rx + s * ry, y + c * ry - s * rx
    tip[0], tip[1] = tx, ty
    err = hypot(tip_ref[0] - tx, tip_ref[1] - ty)
    stamp = pose_stamp
    if rod_tip_stamp > stamp:
        stamp = rod_tip_stamp
    if tip_ref_stamp > stamp:
        stamp = tip_ref_stamp
    if i[T_FIRST] == NONE:
        return err, stamp, stamp
    i[T_LAST] = t
    i[TICKS] += 1
    if err > f[MAX_ERR]:
        f[MAX_ERR] = err
    err2 = err * err
    f[SUM_ERR2] += err2                     # a nan error stays in the sum: non-finite
    k = i[PHASE]
    while t >= bounds[k + 1]:
        k += 1
    if k >= 0:
        i[PHASE] = k
        phase_ticks[k] += 1
        phase_sum2[k] += err2
        if err > phase_max[k]:
            phase_max[k] = err
    p0, p1 = abs(phi[0]), abs(phi[1])
    tilt = p0 if p0 > p1 else p1
    if tilt > f[MAX_PHI]:
        f[MAX_PHI] = tilt
    f[SUM_PHI2] += tilt * tilt
    moved = hypot(dx + ox - f[ORIGIN_X], dy + oy - f[ORIGIN_Y])
    if moved > f[MAX_EXCURSION]:
        f[MAX_EXCURSION] = moved
    if i[FALLEN_AT] == NONE and fallen >= 0.5:
        i[FALLEN_AT] = t
    if disturbance != NONE and t >= disturbance:
        if tilt > f[PEAK_AFTER]:
            f[PEAK_AFTER] = tilt
        if i[EXCURSION_AT] == NONE:
            if tilt >= excursion:
                i[EXCURSION_AT] = t
        elif i[RECOVERED_AT] == NONE:
            if tilt >= threshold or i[FALLEN_AT] != NONE:
                i[BELOW_SINCE] = NONE
            elif i[BELOW_SINCE] == NONE:
                i[BELOW_SINCE] = t
            elif t - i[BELOW_SINCE] >= hold:
                i[RECOVERED_AT] = i[BELOW_SINCE]
    return err, stamp, stamp


@kernel
def scenario_step(t, clock, pose, heading, rod_tip, tip_ref, phi, fallen, pose_stamp,
                  rod_tip_stamp, tip_ref_stamp, f, i, phase_ticks, phase_max, phase_sum2,
                  bounds, start, relative, disturbance, hold, excursion, threshold, tip):
    """`scenario_tick` with a scalar heading, at the time since the first tick (`elapsed`
    over `clock`: on the wall clock t is the monotonic clock's)."""
    return scenario_tick(elapsed(clock, t), pose, float(heading), rod_tip, tip_ref, phi,
                         fallen, pose_stamp, rod_tip_stamp, tip_ref_stamp, f, i, phase_ticks,
                         phase_max, phase_sum2, bounds, start, relative, disturbance, hold,
                         excursion, threshold, tip)


@kernel
def scenario_step_pose(t, clock, pose, heading, rod_tip, tip_ref, phi, fallen, pose_stamp,
                       rod_tip_stamp, tip_ref_stamp, f, i, phase_ticks, phase_max, phase_sum2,
                       bounds, start, relative, disturbance, hold, excursion, threshold, tip):
    """`scenario_tick` with the heading the last of a pose, at the time since the first tick
    (as `scenario_step`)."""
    return scenario_tick(elapsed(clock, t), pose, float(heading[len(heading) - 1]), rod_tip,
                         tip_ref, phi, fallen, pose_stamp, rod_tip_stamp, tip_ref_stamp, f, i,
                         phase_ticks, phase_max, phase_sum2, bounds, start, relative,
                         disturbance, hold, excursion, threshold, tip)


STEP = ("t, _clock, pose, heading, rod_tip, tip_ref, phi, fallen, @pose, @rod_tip, @tip_ref, "
        "_f, _i, _phase_ticks, _phase_max, _phase_sum2, _bounds, _start_ns, _relative, "
        "_disturbance_ns, _hold_ns, p.excursion, p.threshold, tip -> tip_error, @tip_error, "
        "@tip")
"""The kernel's arguments (`Scenario.step` calls it so)."""



@register("scenario")
class Scenario(Block):
    """tip = R(−a) (pose_xy − origin + rod_tip) (2-60), tip_error = |tip_ref − tip|; the run's
    figures in metrics() (METRICS). With `start`, in the first tick at or after `start`:
    origin := the base's true position, a := its true heading (pose[2]; 0 for an (x, y) pose)
    minus the controller's `heading` (the controller's {G} axes, seen in the plant's); 0
    before it; the figures count from that tick on. Without: origin 0, a 0, figures from the
    first tick.

    Recovery (3.2) needs a real excursion: from the disturbance's start on, |phi| (either
    axis) must first reach `excursion` (else: no excursion, a failed scenario); after that,
    the disturbance counts as recovered at the start of the first stretch in which |phi|
    stays below `threshold` for `hold` seconds; the recovery time is that start minus the
    disturbance's start. A fallen rod never counts as recovered. The excursion of the base
    is its largest distance from the origin. `phases` name the parts of the run (each from
    its start to the next one's, the last to the end): tip error figures per phase.
    """

    class Params(BlockParams):
        disturbance: Disturbance | None = Field(None, description="the rod's disturbance "
                                                "(pendulum_plant's param; its start is used); "
                                                "null: none")
        excursion: float = Field(0.05, gt=0, description="|phi| the disturbance must reach "
                                 "for a recovery to count [rad] (the thesis's tap: ~0.15 "
                                 "on graphs/sim.yaml)")
        threshold: float = Field(0.01, gt=0, description="|phi| below this counts as "
                                 "balanced again [rad] (issue 4: 0.01)")
        hold: Seconds = Field(1.0, gt=0, description="how long |phi| must stay below the "
                              "threshold to count as recovered [s]")
        start: Seconds | None = Field(None, ge=0, description="the start of balancing [s]: "
                                      "figures count from here, positions relative to the "
                                      "base here; null: from the first tick, as the plant's")
        phases: dict[str, Seconds] = Field({}, description="name: start [s] of each phase of "
                                           "the run, in order (each lasts to the next's "
                                           "start, the last to the end); {}: none")
        fall_angle: float = Field(0.5, gt=0, description="|phi| at which the rod falls [rad] "
                                  "(pendulum_plant's fall_limit), for max_phi_fraction")

        @field_validator("phases")
        @classmethod
        def _in_order(cls, phases):
            for name in phases:
                if not name.isidentifier():
                    raise ValueError(f"phase name {name!r} must be an identifier (it names "
                                     f"metrics)")
            starts = list(phases.values())
            if starts != sorted(starts):
                raise ValueError(f"phases must be in the order of their starts, got "
                                 f"{', '.join(f'{n}: {t:g} s' for n, t in phases.items())}")
            return phases

    tip_ref = Input(2, unit="m", doc="tip setpoint (x, y) in {G}")
    pose = Input(None, unit="m", doc="the base's true position: (x, y) or pose (x, y, phi)")
    rod_tip = Input(2, unit="m", doc="the tip relative to the base in {G}, l sin phi")
    phi = Input(2, unit="rad", doc="the rod's true angles")
    heading = Input(None, default=0.0, unit="rad", doc="the controller's heading phi_GL, or "
                    "its pose (x, y, phi_GL); used at `start`; unconnected: 0")
    fallen = Input((), default=0.0, doc="1.0 once the rod fell")
    # stamped by the block: the newest of pose, rod_tip and tip_ref (not phi, heading, fallen)
    tip = Output(2, unit="m", doc="the true tip in {G} (2-60)", stamp="self",
                 components=("x", "y"))
    tip_error = Output((), unit="m", doc="|tip_ref − tip|", stamp="self")
    calls_compiled_kernels = True

    def setup(self):
        dist = self.p.disturbance
        self._dist_ns = None if dist is None else to_ns(dist.start)
        self._disturbance_ns = NONE if dist is None else self._dist_ns
        self._hold_ns = to_ns(self.p.hold)
        self._start_ns = 0 if self.p.start is None else to_ns(self.p.start)
        self._relative = self.p.start is not None
        self._phase_names = list(self.p.phases)
        # the boundaries: phase i from _bounds[i] to _bounds[i + 1]; the last to the end
        self._bounds = integers([to_ns(t) for t in self.p.phases.values()] + [1 << 62])
        fn = scenario_step if self.heading.shape == () else scenario_step_pose
        self.kernels = {"step": Kernel(fn, STEP)}
        self._kernel = fn
        self.reset()

    @action
    def reset(self):
        self._f = to_vector([0.0] * 12)
        self._f[COS] = 1.0
        self._i = integers([0] + [NONE] * 6 + [-1])
        n = max(len(self._phase_names), 1)     # (one unused when there are none)
        self._phase_ticks = integers([0] * n)
        self._phase_max = to_vector([0.0] * n)
        self._phase_sum2 = to_vector([0.0] * n)
        self._clock = integers([0, 0])         # [started, the first tick's t] (`elapsed`)

    def step(self, t):
        """The kernel, called compiled."""
        self.tip_error.value, self.tip_error.timestamp, self.tip.timestamp = \
            self._kernel.compiled(
                t, self._clock, self.pose.value, self.heading.value, self.rod_tip.value,
                self.tip_ref.value, self.phi.value, self.fallen.value, self.pose.timestamp,
                self.rod_tip.timestamp, self.tip_ref.timestamp, self._f, self._i,
                self._phase_ticks, self._phase_max, self._phase_sum2, self._bounds,
                self._start_ns, self._relative, self._disturbance_ns, self._hold_ns,
                self.p.excursion, self.p.threshold, self.tip.value)

    def _time(self, index) -> int | None:
        """A time of the state (ns), None: not yet."""
        value = int(self._i[index])
        return None if value == NONE else value

    # the figures so far, by name (`metrics` reads them; the kernel's arrays hold them)
    _ticks = property(lambda self: int(self._i[TICKS]))
    _t_first = property(lambda self: self._time(T_FIRST))
    _t_last = property(lambda self: self._time(T_LAST))
    _excursion_at = property(lambda self: self._time(EXCURSION_AT))
    _recovered_at = property(lambda self: self._time(RECOVERED_AT))
    _below_since = property(lambda self: self._time(BELOW_SINCE))
    _fallen_at = property(lambda self: self._time(FALLEN_AT))
    _max_err = property(lambda self: float(self._f[MAX_ERR]))
    _sum_err2 = property(lambda self: float(self._f[SUM_ERR2]))
    _max_phi = property(lambda self: float(self._f[MAX_PHI]))
    _sum_phi2 = property(lambda self: float(self._f[SUM_PHI2]))
    _max_excursion = property(lambda self: float(self._f[MAX_EXCURSION]))
    _peak_after = property(lambda self: float(self._f[PEAK_AFTER]))

    # ---- figures -------------------------------------------------------------------------
    @property
    def recovery_time(self) -> float | None:
        """Seconds from the disturbance to the start of the calm stretch; None: not (yet)."""
        if self._recovered_at is None:
            return None
        return (self._recovered_at - self._dist_ns) * 1e-9

    def recovery(self) -> str:
        """The disturbance's outcome: one of RECOVERED … NO_DISTURBANCE."""
        if self._dist_ns is None:
            return NO_DISTURBANCE
        if self._recovered_at is not None:
            return RECOVERED
        if self._t_last is None or self._t_last < self._dist_ns:
            return AFTER_THE_RUN
        if self._excursion_at is None:
            return NO_EXCURSION
        if self._t_last - self._dist_ns < self.p.hold * 1e9 or self._below_since is not None:
            return TOO_SOON                   # (calm at the end, for less than `hold`)
        return NOT_RECOVERED

    def metric_kinds(self) -> dict[str, type]:
        """Every metric's name → float or str, in the order of metrics() (known before the
        run: a sweep's columns)."""
        kinds = {}
        for key, (unit, _) in METRICS.items():
            for name in ([key.replace("PHASE", p) for p in self._phase_names]
                         if "PHASE" in key else [key]):
                kinds[name] = str if unit == "" else float
        return kinds

    def metrics(self) -> dict[str, float | str]:
        """The run's figures (METRICS), by name; {} before the first counted tick."""
        if not self._ticks:
            return {}
        n = self._ticks
        figures: dict[str, float | str] = {
            "start_s": self._t_first * 1e-9,
            "duration_s": (self._t_last - self._t_first) * 1e-9,
            "max_tip_error_m": self._max_err,
            "rms_tip_error_m": math.sqrt(self._sum_err2 / n),
        }
        for name, ticks, peak, sum2 in zip(self._phase_names, self._phase_ticks,
                                           self._phase_max, self._phase_sum2):
            ticks, peak, sum2 = int(ticks), float(peak), float(sum2)
            figures[f"max_tip_error_{name}_m"] = peak if ticks else NAN
            figures[f"rms_tip_error_{name}_m"] = math.sqrt(sum2 / ticks) if ticks else NAN
        recovery = self.recovery()
        started = recovery not in (NO_DISTURBANCE, AFTER_THE_RUN)
        figures.update({
            "max_phi_rad": self._max_phi,
            "rms_phi_rad": math.sqrt(self._sum_phi2 / n),
            "max_phi_fraction": self._max_phi / self.p.fall_angle,
            "max_excursion_m": self._max_excursion,
            "disturbance_s": NAN if self._dist_ns is None else self._dist_ns * 1e-9,
            "peak_phi_after_disturbance_rad": self._peak_after if started else NAN,
            "recovery": recovery,
            "recovery_time_s": NAN if self._recovered_at is None else self.recovery_time,
            "rod": STAYED_UP if self._fallen_at is None else FELL,
            "time_to_fall_s": (NAN if self._fallen_at is None
                               else (self._fallen_at - self._t_first) * 1e-9),
        })
        return figures

    def summary(self):
        """The metrics (their names carry the units), and the disturbance in a sentence."""
        figures = self.metrics()
        if figures and self._dist_ns is not None:
            at = f"at {self._dist_ns * 1e-9:g} s, "
            recovery = figures["recovery"]
            if recovery == RECOVERED:
                figures["disturbance"] = (f"{at}recovered (|phi| < {self.p.threshold:g} rad "
                                          f"for {self.p.hold:g} s) at "
                                          f"{self._recovered_at * 1e-9:.3f} s, "
                                          f"{self.recovery_time:.3f} s later")
            elif recovery == NO_EXCURSION:
                figures["disturbance"] = (f"{at}NO EXCURSION (|phi| stayed below "
                                          f"{self.p.excursion:g} rad): nothing to recover from")
            elif recovery == NOT_RECOVERED:
                figures["disturbance"] = f"{at}NOT recovered"
            elif recovery == TOO_SOON:
                ended = (self._t_last - self._dist_ns) * 1e-9
                later = f"{at}not judged: the run ended {ended:.3f} s later"
                calm = self._below_since
                figures["disturbance"] = (
                    f"{later}, before |phi| could stay below {self.p.threshold:g} rad for "
                    f"{self.p.hold:g} s" if calm is None else
                    f"{later}, |phi| below {self.p.threshold:g} rad for its last "
                    f"{(self._t_last - calm) * 1e-9:.3f} s, less than {self.p.hold:g} s")
            else:
                figures["disturbance"] = f"{at}{recovery}"
        return figures


def metrics(blocks) -> dict[str, float | str]:
    """Every scenario block's metrics, keyed BLOCK.NAME (`scenario.rms_tip_error_m`):
    `blocks` is a run's Result.blocks (or a graph's)."""
    figures = {}
    for name, block in blocks.items():
        if isinstance(block, Scenario):
            figures.update({f"{name}.{key}": value for key, value in block.metrics().items()})
    return figures


def metric_kinds(blocks) -> dict[str, type]:
    """The names of metrics(blocks), with their kind (float or str), before a run."""
    kinds = {}
    for name, block in blocks.items():
        if isinstance(block, Scenario):
            kinds.update({f"{name}.{key}": kind for key, kind in block.metric_kinds().items()})
    return kinds
