blockflow: 1
imports:
  - sub/blocks_syntax.py
  - sub/blocks_raise.py
  - sub/blocks_not_a_block.py
  - sub/blocks_none.py
  - sub/missing.py
  - no_such_module_xyz
domains: {control: {period: 1ms}}
blocks:
  c: {type: constant, params: {value: 1}}
# expect: 3:5: imports: cannot import 'sub/blocks_syntax.py': invalid syntax (tests/bad/sub/blocks_syntax.py:1:12)
# expect: 4:5: imports: cannot import 'sub/blocks_raise.py': RuntimeError: no hardware here (tests/bad/sub/blocks_raise.py:1)
# expect: 5:5: imports: 'sub/blocks_not_a_block.py': block type 'not_a_block_test' (NotABlock) is not a Block subclass
# expect: 6:5: imports: 'sub/blocks_none.py' registers no block (decorate a Block subclass with @register("name"))
# expect: 7:5: imports: cannot import 'sub/missing.py': file not found: tests/bad/sub/missing.py
# expect: 8:5: imports: cannot import 'no_such_module_xyz': ModuleNotFoundError: No module named 'no_such_module_xyz'
