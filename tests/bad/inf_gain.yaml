blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g:
    type: gain
    params: {k: -.inf}
    inputs: {u: c.y}
# expect: 7:17: block 'g' (gain): params: k: Input should be a finite number; or Input should be a valid list
