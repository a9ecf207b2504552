blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
---
blocks: {}
# expect: 5:1: a second YAML document ('---'): a file holds one document
