"""The safety hardware around the OmniMoBot, for simulation: watchdog relay, operator panel."""

from __future__ import annotations

from pydantic import Field, model_validator

from .. import needs
from ..block import Block, BlockParams, Input, Output, action
from ..registry import register
from ..units import Seconds, to_ns


@register("watchdog_relay")
class WatchdogRelay(Block):
    """Motor power cut by a watchdog (Appendix D: watchdog relay on the mainboard switching
    the 60 A solid-state relay): power is on while the `watchdog` input changed within the
    last `timeout`; then `y = u`, otherwise `y = 0` whatever the duty cycles `u` say.
    Power is off until the first change (the software has not started toggling yet).

    Timestamps: `y` carries u's (power on) or the newer of u's and watchdog's (power off);
    `power` carries watchdog's (set by the block).
    """

    stamp = "self"        # conditional: y from u alone while on; power from watchdog alone

    class Params(BlockParams):
        timeout: Seconds = Field(0.02, description="watchdog timeout in s: power drops when the "
                                                   "input has not changed for longer")

    u = Input(None, default=0.0, doc="duty cycles or any motor command (optional)")
    watchdog = Input((), default=0.0, doc="the toggling watchdog signal")
    y = Output(like="u", doc="u while the motor power is on, else 0")
    power = Output((), doc="1 while the motor power is on, else 0")

    def setup(self):
        if self.p.timeout <= 0:
            raise ValueError("timeout must be positive")
        self._timeout_ns = to_ns(self.p.timeout)
        self._vector = self.y.shape != ()
        self.reset()

    @action
    def reset(self):
        """Power off until the watchdog changes again."""
        self._last_value = self.watchdog.value
        self._changed_ns = None

    def step(self, t):
        w = self.watchdog.value
        if w != self._last_value:
            self._last_value = w
            self._changed_ns = t
        on = self._changed_ns is not None and t - self._changed_ns <= self._timeout_ns
        u = self.u
        if on:
            if self._vector:
                self.y.value[...] = u.value
            else:
                self.y.value = u.value
            self.y.timestamp = u.timestamp
        else:
            if self._vector:
                self.y.value.fill(0.0)
            else:
                self.y.value = 0.0
            self.y.timestamp = max(u.timestamp, self.watchdog.timestamp)
        self.power.value = 1.0 if on else 0.0
        self.power.timestamp = self.watchdog.timestamp

    def summary(self):
        return {"power": "on" if self.power.value else "off"}


class ScriptStep(BlockParams):
    """One thing the operator does at time `at`: press a button for `hold` seconds, set
    buttons to values, or type an operator command (an event marked `operator: true`)."""

    at: Seconds = Field(ge=0, description="time of the step [s]")
    press: str | None = Field(None, description="button pressed at `at`, released `hold` later")
    hold: Seconds = Field(0.1, gt=0, description="how long `press` holds the button [s]")
    set: dict[str, bool] | None = Field(None, description="buttons set to 0/1 at `at`")
    command: str | None = Field(None, description="operator command for the safety system, "
                                                  "as typed at the keyboard (e.g. Do_Init)")

    @model_validator(mode="after")
    def _one_thing(self):
        given = [k for k in ("press", "set", "command") if getattr(self, k) is not None]
        if len(given) != 1:
            raise ValueError(f"a script step does one thing: give exactly one of press, set, "
                             f"command (got {', '.join(given) or 'none'})")
        for button in [self.press] if self.press is not None else list(self.set or ()):
            if button not in OperatorPanel.BUTTONS:
                raise ValueError(f"no button {button!r}; buttons: "
                                 f"{', '.join(OperatorPanel.BUTTONS)}")
        return self


@register("operator_panel")
class OperatorPanel(Block):
    """The operator's safety inputs as 0/1 signals (4.3.2): `estop_ok` (the safety circuit is
    released: true after its reset button), the `approval` and `emergency_reset` buttons.
    In simulation and tests a hand on the panel is `set(button, value)`, or a `script` of
    timed steps: button presses and the operator's commands to the safety system (what a
    person types at `blockflow run`'s keyboard; the safety system hands itself to the panel
    through `attach_safety`). On the robot the digital inputs of the I/O binding provide the
    same outputs. Sources: stamped t; a step at time T acts in the first tick at least T
    after the run's start (the safety system's `origin_ns`, else the first tick's t: 0 on
    the simulated clock, the monotonic clock's reading on the wall clock); replies are
    logged with the time since the start.
    """

    BUTTONS = ("estop_ok", "approval", "emergency_reset")

    class Params(BlockParams):
        estop_ok: bool = Field(True, description="the safety circuit is released at start")
        approval: bool = Field(False, description="approval button pressed at start")
        emergency_reset: bool = Field(False, description="emergency reset button pressed at start")
        script: list[ScriptStep] = Field([], description="timed steps of the operator "
                                         "(press, set, command), in any order")

    estop_ok = Output((), doc="1: the safety circuit is released (e-stop OK)")
    approval = Output((), doc="1: the approval button is pressed")
    emergency_reset = Output((), doc="1: the emergency reset button is pressed")

    @classmethod
    def needs(cls, params):
        """A script that types operator commands needs the safety system they go to."""
        if any(step.command is not None for step in params.script):
            return [needs.Safety("its script types operator commands")]
        return []

    def setup(self):
        self._signals = [getattr(self, name) for name in self.BUTTONS]
        actions = []                      # (time ns, order, kind, payload)
        for i, step in enumerate(self.p.script):
            at = to_ns(step.at)
            if step.press is not None:
                actions.append((at, i, "set", {step.press: True}))
                actions.append((at + to_ns(step.hold), i, "set", {step.press: False}))
            elif step.set is not None:
                actions.append((at, i, "set", step.set))
            else:
                actions.append((at, i, "command", step.command))
        self._script = sorted(actions, key=lambda a: (a[0], a[1]))
        self._safety = None
        self.replies: list[tuple[float, str, str]] = []
        """(time s, command, the safety system's reply) for each scripted command."""
        self.reset()

    def attach_safety(self, safety) -> None:
        """Called by the safety system when it is built: scripted commands go to it. Each
        command must be one of its operator events."""
        allowed = {e for e, spec in safety.levels.events.items() if spec.operator}
        for _, _, kind, payload in self._script:
            if kind == "command" and payload not in allowed:
                raise ValueError(f"block {self.name!r} (operator_panel): script command "
                                 f"{payload!r} is not an operator event of the safety levels; "
                                 f"operator events: {', '.join(sorted(allowed))}")
        self._safety = safety

    @action
    def reset(self):
        """Back to the initial states; the script starts again."""
        self.values = [float(getattr(self.p, name)) for name in self.BUTTONS]
        self._next = 0
        self._next_ns = self._script[0][0] if self._script else None
        self._start_ns: int | None = None
        self.replies.clear()

    @action
    def set(self, button: str, value: float):
        """Press (1) or release (0) a button, or open/close the safety circuit (estop_ok)."""
        if button not in self.BUTTONS:
            raise ValueError(f"block {self.name!r}: no button {button!r}; buttons: "
                             f"{', '.join(self.BUTTONS)}")
        self.values[self.BUTTONS.index(button)] = 1.0 if value else 0.0

    def _run_script(self, t):
        """`t`: time since the run's start."""
        script = self._script
        while self._next < len(script) and script[self._next][0] <= t:
            _, _, kind, payload = script[self._next]
            self._next += 1
            if kind == "set":
                for button, value in payload.items():
                    self.set(button, value)
            elif self._safety is None:
                raise ValueError(f"block {self.name!r} (operator_panel): script command "
                                 f"{payload!r} needs a safety system; the graph has no 'safety:'")
            else:
                reply = self._safety.operator_command(payload, origin=f"{self.name} script")
                self.replies.append((t * 1e-9, payload, reply))
        self._next_ns = script[self._next][0] if self._next < len(script) else None

    def step(self, t):
        if self._start_ns is None:      # the run's start: the safety system's, if any
            self._start_ns = t if self._safety is None else min(t, self._safety.origin_ns)
        if self._next_ns is not None and t - self._start_ns >= self._next_ns:
            self._run_script(t - self._start_ns)
        for signal, value in zip(self._signals, self.values):
            signal.value = value
