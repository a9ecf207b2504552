# A device lost raises Device_lost: Running -> Emergency (the lamp shows the level).
safety: 1
name: device
start: Running
fault: {event: Fault, events: {device: Device_lost}}
outputs:
  lamp: {target: null}
events:
  Fault: {}
  Device_lost: {}
levels:
  Running:
    number: 300
    outputs: {lamp: 1}
    events: {Fault: Emergency, Device_lost: Emergency}
  Emergency:
    number: 100
    outputs: {lamp: 0}
    events: {}
