blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: !!float abc}}
  d: {type: constant, params: {value: !!int 1.5}}
# expect: 4:39: 'abc' is not a valid !!float
# expect: 5:39: '1.5' is not a valid !!int
