# expect: expected UTF-8
rig: ../../../configs/emfs_fuel.yaml
description: café
