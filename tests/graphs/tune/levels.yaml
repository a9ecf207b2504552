# Two levels for the tune tests: params may be retuned in Tuning, not in Locked.
safety: 1
name: tune-light
domain: control
start: Tuning
fault: {event: Fault}
outputs:
  lamp: {target: null}
events:
  Fault: {}
  Lock: {operator: true}
  Unlock: {operator: true}
levels:
  Tuning:
    number: 300
    outputs: {lamp: 1}
    events: {Lock: Locked, Fault: Locked}
  Locked:
    number: 200
    tuning: forbidden
    outputs: {lamp: 0}
    events: {Unlock: Tuning}
