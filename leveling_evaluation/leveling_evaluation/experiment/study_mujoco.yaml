# The study on the MuJoCo engine (`make results`; docs/results.md "On the second plant"):
# the nominal condition and one level of each of three factors, with every other key of
# study_default.yaml. A MuJoCo episode costs about 20 native ones (docs/rig.md "Two
# engines"), so this is the set the issue asks for, not the whole grid: each level is the
# one where the native study's interval is furthest from 1 or success starts to fall.
engine: mujoco
factors:
  - name: sensor noise
    field: noise_std_deg
    unit: deg
    levels: [0.1]
  - name: payload swing
    field: wind_force_std_n
    unit: N
    levels: [2.0]
  - name: actuator backlash
    field: unit_backlash_mm
    unit: mm
    levels: [1.0]
