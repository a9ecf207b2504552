blockflow: 1
domains:
  control: {period: 1ms}
plots:
  step:
    groups:
      - {title: nothing to draw}
      - {signals: [c.y], paths: [[c.y, c.y]]}
      - {signals: [c.y], world: room.yaml}
  empty: {groups: []}
blocks:
  c: {type: constant, params: {value: 1.0}}
# expect: 7:9: plots.step.groups.0: Value error, a plot group has signals/setpoints (over time) or paths (in the plane), not both and not neither
# expect: 8:9: plots.step.groups.1: Value error, a plot group has signals/setpoints (over time) or paths (in the plane), not both and not neither
# expect: 9:9: plots.step.groups.2: Value error, world: goes with paths
# expect: 10:19: plots.empty.groups: List should have at least 1 item after validation, not 0
