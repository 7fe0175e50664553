# expect: YAML tag "!!python/name:os.system" is not allowed
rig: ../../../configs/emfs_fuel.yaml
description: !!python/name:os.system ''
