blockflow: 1
domains: {control: {period: 1ms}}
blokcs:
  c: {type: constant, params: {value: 1}}
# expect: 3:1: unknown key 'blokcs' (did you mean 'blocks'?); allowed: blockflow, name, description, params, domains, safety, run, record, blocks, inputs, outputs, plots
