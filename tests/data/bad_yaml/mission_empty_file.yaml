# expect: (top level): expected a mapping of keys, got empty
