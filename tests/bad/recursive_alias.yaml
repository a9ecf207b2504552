blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: &a [1, *a]}}
# expect: 4:46: alias '*a' is inside the collection '&a' it names (a recursive structure)
