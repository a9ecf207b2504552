blockflow: 1
domains:
  control: {period: 10ms}
blocks:
  buttons:
    type: operator_panel
    params:
      script: [{at: 0.1s, command: Do_Init}]
# expect: 5:3: block 'buttons' (operator_panel): needs a safety system (its script types operator commands); the graph has no 'safety:' levels file
