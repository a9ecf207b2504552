blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  s: {type: subsystem, file: sub/good_inner.yaml, params: {k: .nan}, inputs: {u: c.y}}
# the subsystem's k is given by the block that includes it
# expect: 5:63: block 's.g' (gain): params: k: Input should be a finite number; or Input should be a valid list (the value of ${k}, used at tests/bad/sub/good_inner.yaml:6:31)
