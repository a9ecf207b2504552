blockflow: 1
params: {K: 2.0}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: "${K +* 2}"}}
# expect: 5:45: ${K +* 2}: not an expression: invalid syntax
