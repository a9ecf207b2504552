# small.yaml with liveness faults declared: 10 deadlines missed in one gap, or a domain
# without a tick for 20 of its periods, is a fault; a lost device raises Device_lost.
safety: 1
name: live
domain: control
start: Running
fault: {event: Fault, overruns: 3, missed: 10, stall_periods: 20, events: {device: Device_lost}}
outputs:
  watchdog: {target: relay.watchdog}
  duty_a: {target: plant.duty_a}
  duty_b: {target: plant.duty_b}
events:
  Fault: {}
  Device_lost: {}
  Resume: {operator: true}
levels:
  Running:
    number: 300
    outputs: {watchdog: toggle, duty_a: leave, duty_b: leave}
    events: {Fault: Emergency, Device_lost: Emergency}
  Emergency:
    number: 100
    outputs: {watchdog: 0, duty_a: 0, duty_b: 0}
    events: {Resume: Running}
