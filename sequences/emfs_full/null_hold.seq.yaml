# The servos at their null voltages (IGV 5.5 V, PTS 3.3 V: seed 003 sec. VI) hold still: drift below
# 1 % of stroke per second (0.6 mm/s IGV, 0.45 mm/s PTS), from the true actuator positions filtered
# over 0.2 s (measured ~0.1 / 0.06 mm/s, the residue of the DECU's last command).
name: emfs_full null-voltage hold
rig: ../../configs/emfs_full.yaml
tags: [emfs, servo]
steps:
  - wait: 2
  - set: {target: emfs.igv_voltage_v, value: 5.5}
  - set: {target: emfs.pts_voltage_v, value: 3.3}
  - wait: 1
  - measure:
      over_s: 3
      measurements:
        - {name: IGV drift, kind: max, unit: mm/s, high: 0.6, value: "abs(der(filt(emfs.igv_true_mm, 0.2)))"}
        - {name: PTS drift, kind: max, unit: mm/s, high: 0.45, value: "abs(der(filt(emfs.pts_true_mm, 0.2)))"}
