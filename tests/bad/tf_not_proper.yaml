blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  plant:
    type: transfer_function
    params:
      num: [1, 0, 0]
      den: [1, 2]
      method: zoh
    inputs: {u: c.y}
# expect: 8:7: block 'plant' (transfer_function): params: Value error, not proper: num has degree 2, den degree 1 (a realisable system needs deg num <= deg den)
