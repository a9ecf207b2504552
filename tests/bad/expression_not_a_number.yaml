blockflow: 1
params: {K: 2.0, name: abc, pd: {kp: 1}}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: "${sqrt(K) + name}"}}
  d: {type: constant, params: {value: "${2 * pd}"}}
# a value that is not a number is placed where it is written
# expect: 2:24: ${sqrt(K) + name}: 'name' is 'abc', not a number (an expression computes with numbers only, used at tests/bad/expression_not_a_number.yaml:5:52)
# expect: 2:33: ${2 * pd}: 'pd' is {'kp': 1}, not a number (an expression computes with numbers only, used at tests/bad/expression_not_a_number.yaml:6:46)
