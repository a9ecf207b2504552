blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: *nowhere}}
# expect: 4:39: undefined alias '*nowhere'
