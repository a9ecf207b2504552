blockflow: 1
params: {f0: 1.0, D: 0.7}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: "${2 * pi * f1 * D}"}}
# expect: 5:51: undefined parameter '${f1}'
