# Experiment design: which triad and which A/D rate reach which accuracy, on
# the default (harder) rig. QA700 (Table 1, with each sensor's own axis
# misalignment) against QA3000 (assumed figures; both presets in
# systems/triaxial_accelerometer_params.py), 500 Hz (the paper's, Section
# 3.1) against 2 kHz sampling (ad.sample_period 2 ms and 0.5 ms). The A/D
# period must be a whole number of plant steps and the analog filter's step
# is the plant step, so every design point runs the plant at 0.5 ms (an
# ASSUMPTION: half the default step, so both rates are exact).
#
# The handle length (0.4 vs 0.9 m) is not a scenario key yet: the handle is
# kinematics.sarcos.HANDLE_LENGTH_M (0.5 m, the paper's), fixed in the
# nominal tool transform and the arm plant. Once the scenario carries it,
# add it under vary, e.g. handle_length_m: [0.4, 0.9].
scenario: default
trials: 10
methods: [direct, encoder-velocity]
seed: 0
set:
  plant_time_step_s: 0.0005
  ad.filter_period: 0.0005
vary:
  triad.preset: [qa700, qa3000]
  ad.sample_period: [0.002, 0.0005]
