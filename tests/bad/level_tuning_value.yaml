blockflow: 1
domains: {control: {period: 10ms}}
safety: sub/levels_tuning.yaml
blocks:
  c: {type: constant, params: {value: 1}}
# expect: sub/levels_tuning.yaml:19:13: levels.Locked.tuning: Input should be 'allowed' or 'forbidden'
