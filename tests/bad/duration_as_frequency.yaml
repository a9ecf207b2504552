blockflow: 1
domains:
  control: {period: 1ms}
run: {duration: 1kHz}
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 4:17: run.duration: Value error, '1kHz' is a frequency; a duration is meant here (write it with s, ms, us, ns or min, e.g. '1ms')
