blockflow: 1
domains:
  control: {period: 1 parsec}
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 3:21: domains.control.period: Value error, unknown unit 'parsec' in '1 parsec' (use s, ms, us, ns, min, Hz or kHz)
