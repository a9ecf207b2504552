blockflow: 1
params: {k: 2.0}
inputs: [u]
outputs: {y: g.y}
blocks:
  g: {type: gain, params: {k: "${k}"}, inputs: {u: in.u}
