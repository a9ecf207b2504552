# A billion laughs: 10^9 values from 500 bytes
blockflow: 1
domains: {c: {period: 1ms}}
params:
  a: &a [lol,lol,lol,lol,lol,lol,lol,lol,lol]
  b: &b [*a,*a,*a,*a,*a,*a,*a,*a,*a]
  c: &c [*b,*b,*b,*b,*b,*b,*b,*b,*b]
  d: &d [*c,*c,*c,*c,*c,*c,*c,*c,*c]
  e: &e [*d,*d,*d,*d,*d,*d,*d,*d,*d]
  f: &f [*e,*e,*e,*e,*e,*e,*e,*e,*e]
  g: &g [*f,*f,*f,*f,*f,*f,*f,*f,*f]
  h: &h [*g,*g,*g,*g,*g,*g,*g,*g,*g]
  i: &i [*h,*h,*h,*h,*h,*h,*h,*h,*h]
blocks:
  k: {type: constant, params: {value: "${i}"}}
# expect: 10:10: alias '*e' (66,430 values) brings what aliases add to this file to 141,148 values, more than the 100,000 allowed (an alias bomb?)
