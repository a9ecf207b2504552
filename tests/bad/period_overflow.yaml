blockflow: 1
domains:
  control: {period: 1e300}
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 3:21: domains.control.period: Value error, 1e+300 s is more than a year (the longest accepted)
