# Running leaves the duty cycles to the graph; a lost device raises Device_lost.
safety: 1
name: flink
start: Running
fault: {event: Fault, overruns: 3, events: {device: Device_lost}}
outputs:
  duty_a: {target: motors.duty_a}
  duty_b: {target: motors.duty_b}
events:
  Fault: {}
  Device_lost: {}
levels:
  Running:
    number: 300
    outputs: {duty_a: leave, duty_b: leave}
    events: {Fault: Emergency, Device_lost: Emergency}
  Emergency:
    number: 100
    outputs: {duty_a: 0, duty_b: 0}
    events: {}
