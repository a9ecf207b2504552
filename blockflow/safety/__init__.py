"""The safety system: declared levels, events, checked inputs, gated outputs.

- `spec`: the levels file format and its validation (`load_levels`).
- `plan`: build time: `prepare` (levels file × graph) and `SafetyPlan.attach`.
- `runtime`: `SafetySystem`, the per-tick block, and its log (`LevelChange`, `IgnoredEvent`).
- `table`: `format_table` (the levels × inputs/outputs table, like Fig. 61) and `format_dot`.
- `channel`: the operator command channel for scripts (a UNIX socket); `answer`: a reply
  and whether it is an error.
"""

from .plan import SafetyPlan, prepare
from .runtime import IgnoredEvent, LevelChange, SafetySystem
from .spec import Levels, load_levels
from .table import format_dot, format_table

__all__ = ["IgnoredEvent", "LevelChange", "Levels", "SafetyPlan", "SafetySystem", "format_dot",
           "format_table", "load_levels", "prepare"]
