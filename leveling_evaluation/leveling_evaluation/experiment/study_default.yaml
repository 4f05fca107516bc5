# The default study of `leveling-experiment study` (docs/study.md). A file given with
# --spec replaces any of these keys; --episodes overrides `episodes`.
#
# A condition is one level of one factor with everything else at `defaults`; the nominal
# condition (every factor at its default) is run once and drawn in every factor's panel.
# A level is a number (the field's value), or [lo, hi]: drawn uniformly per pair (per axis
# for a two-axis field). Fields: an EpisodeSpec field, `rig:NAME` (a RigParams field),
# `sensor:NAME` (an InclinometerParams field), or `operator_tolerance_deg` (models trained
# on a simulated manual session whose operator stops within that tolerance range).
episodes: 1000           # pairs per condition (2000 episodes)
duration_s: 20.0
bootstrap: 2000          # bootstrap replicates per condition
batch_pairs: 250         # pairs per simulate() call sent to a worker
protocol_repeats: 1000   # 5-run protocols drawn from each condition's pairs
starts_deg: [[5.8, 2.7], [-5.6, -2.6], [5.0, 5.0], [-5.0, -5.0]]  # the paper's; pair i starts at i mod 4
defaults: {}             # the EpisodeSpec defaults: 50 kg, CoG 0.2 m, noise 0.03 deg, no bias, no gusts
training_adjustments: 200
training_stretch_adjustments: 10  # the session runs as stretches of 10 side by side (0: one)
engine: native           # the rig's engine: native or mujoco (--engine overrides)
factors:
  - name: sensor noise
    field: noise_std_deg
    unit: deg
    levels: [0.01, 0.06, 0.1, 0.2, 0.4]        # spec 0.03
  - name: sensor bias
    field: bias_deg
    unit: deg
    levels: [0.05, 0.1, 0.2, 0.5]              # on both axes, the same in every run
  - name: payload swing
    field: wind_force_std_n
    unit: N
    levels: [0.5, 1.0, 1.5, 2.0, 3.0]          # gust force std; from about 2 N gusts leave the 0.2 deg band
  - name: payload mass
    field: payload_mass_kg
    unit: kg
    levels: [[40, 60], [25, 75], [10, 120]]    # drawn per pair; nominal 50
  - name: CoG depth
    field: cog_depth_m
    unit: m
    levels: [[0.15, 0.25], [0.1, 0.4], [0.05, 0.8]]  # drawn per pair; nominal 0.2
  - name: training-data imprecision
    field: operator_tolerance_deg
    unit: deg
    levels: [[0.1, 0.3], [0.3, 0.8], [0.6, 1.5], [1.0, 2.5]]  # shipped session: 0.1-0.3
  # Uncertainties of a real rig that the simulator models off by default (docs/rig.md).
  - name: actuator backlash
    field: unit_backlash_mm
    unit: mm
    levels: [0.1, 0.5, 1.0, 2.0]               # lead-screw play; 2 mm is worth 0.2 deg
  - name: inclinometer drift
    field: drift_deg_per_sqrt_s
    unit: deg/sqrt(s)
    levels: [0.002, 0.005, 0.01, 0.02]         # bias random walk; 0.02 is 0.09 deg after 20 s
  - name: mounting misalignment
    field: misalignment_deg
    unit: deg
    levels: [0.05, 0.1, 0.2, 0.5]              # about x, y and z, the same in every run
