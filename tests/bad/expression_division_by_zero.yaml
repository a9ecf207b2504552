blockflow: 1
params: {K: 2.0, tau: 0}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: "${K / tau}"}}
# expect: 5:42: ${K / tau}: division by zero in 'K / tau'
