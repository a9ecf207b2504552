blockflow: 1
name: custom block from a local file
imports:
  - my_blocks.py
domains: {control: {period: 1ms}}
run: {duration: 5ms}
record: [f.y]
blocks:
  c: {type: constant, params: {value: 2}}
  f: {type: affine_test, params: {a: 3, b: 1}, inputs: {u: c.y}}
