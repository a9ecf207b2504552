blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  g:
    type: lowpass
    params: {cutoff: 800, order: 2}
    inputs: {u: c.y}
# expect: 6:5: block 'g' (lowpass): cutoff 800 Hz is not below the Nyquist frequency 500 Hz of the domain's period 0.001 s
