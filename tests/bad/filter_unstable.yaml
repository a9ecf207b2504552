blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  f:
    type: highpass
    params: {cutoff: 5, order: 2, damping: 0}
    inputs: {u: c.y}
# expect: 7:44: block 'f' (highpass): params: damping: Input should be greater than 0
