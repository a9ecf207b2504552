blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
  f:
    type: expression
    params:
      formula: "2 * u + sqrt(u) ** __import__('os')"
    inputs: {u: c.y}
  g:
    type: expression
    params: {formula: u * ) 2}
    inputs: {u: c.y}
# expect: 8:36: block 'f' (expression): params: formula: Value error, calling '__import__' (functions: abs, acos, asin, atan, atan2, ceil, cos, cosh, degrees, exp, floor, hypot, log, log10, max, min, radians, round, sin, sinh, sqrt, tan, tanh) is not allowed in an expression
# expect: 12:27: block 'g' (expression): params: formula: Value error, not an expression: unmatched ')'
