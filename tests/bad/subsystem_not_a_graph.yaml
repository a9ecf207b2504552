blockflow: 1
domains: {control: {period: 1ms}}
blocks:
  s: {type: subsystem, file: sub/not_a_graph.yaml}
# a problem of a file that a block includes names the block (the file's own position does not)
# expect: sub/not_a_graph.yaml:1:1: a graph file must be a mapping with 'blockflow: 1' and 'blocks:' (the subsystem of block 's', tests/bad/subsystem_not_a_graph.yaml:4:30)
