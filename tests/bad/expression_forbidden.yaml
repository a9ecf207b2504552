blockflow: 1
params: {K: 2.0}
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: "${K + open('x')}"}}
  d: {type: constant, params: {value: "${(K).real}"}}
# expect: 5:46: ${K + open('x')}: calling 'open' (functions: abs, acos, asin, atan, atan2, ceil, cos, cosh, degrees, exp, floor, hypot, log, log10, max, min, radians, round, sin, sinh, sqrt, tan, tanh) is not allowed in an expression
# expect: 6:43: undefined parameter '${K.real}' (no 'K.real')
