# expect: (top level): expected a mapping of keys, got list
- version: 1
- name: bad
