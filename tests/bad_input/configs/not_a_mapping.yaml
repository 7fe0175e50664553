# expect: a rig config must be a YAML mapping
# a list instead of a mapping
- name: emfs_fuel
