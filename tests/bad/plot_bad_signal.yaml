blockflow: 1
domains:
  control: {period: 1ms}
plots:
  step:
    groups:
      - {setpoints: [ref.y], signals: [pos.y, "pos.y[2]", pos.z, nosuch.y]}
      - {paths: [[vec.y, "vec.y[1]"]], world: no/such/world.yaml}
blocks:
  ref: {type: constant, params: {value: 1.0}}
  vec: {type: constant, params: {value: [1.0, 2.0]}}
  pos: {type: integrator, inputs: {u: ref.y}}
# expect: 7:47: plot 'step': 'pos.y[2]': no component 2 (the signal has a scalar)
# expect: 7:59: plot 'step': 'pos.z': block 'pos' has no output 'z'
# expect: 7:66: plot 'step': 'nosuch.y': no block 'nosuch'
# expect: 8:19: plot 'step': 'vec.y': a path's x and y are single components (write vec.y[i]; the signal has shape (2,))
# expect: 8:47: plot 'step': world file not found: no/such/world.yaml
