blockflow: 1
domains: {control: {period: 1ms}}
record: [c.y, c.z]
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 3:15: record: block 'c' (constant) has no output 'z'; outputs: y
