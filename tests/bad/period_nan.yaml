blockflow: 1
domains:
  control: {period: .nan}
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 3:21: domains.control.period: Value error, a duration must be finite, got nan
