blockflow: 1
domains: {control: {period: 1ms}}
record:
  file: run.txt
  flsh: 2s
  signals: [c.z, {signal: c.y, evry: 2}]
blocks:
  c: {type: constant, params: {value: 1}}
# the record: section is checked with the graph, each problem where it is written (a port
# that is not there was found only by `run`, as if from --record; the file's format too, as
# --output; a key of the mapping was listed with the entries' keys)
# expect: 4:9: record.file: Value error, run.txt: unknown recording format '.txt'; use .mcap or .npz (to get parquet or csv: blockflow export REC.mcap --to parquet)
# expect: 5:3: unknown key 'flsh' (did you mean 'flush'?); allowed: file, flush, stamps, signals
# expect: 6:32: unknown key 'evry' (did you mean 'every'?); allowed: signal, every
