# Experiment design: which triad, which A/D rate and which handle reach
# which accuracy, on the harder rig (1-2 mrad triad axes, cross-axis terms,
# held joints that deflect) with the short protocol of scenario quick-hard.
# QA700 (Table 1, with each sensor's own axis misalignment) against QA3000
# (assumed figures; both presets in systems/triaxial_accelerometer_params.py),
# 500 Hz (the paper's, Section 3.1) against 2 kHz sampling (ad.sample_period
# 2 ms and 0.5 ms), a 0.4 m against a 0.9 m handle (the paper's is 0.5 m,
# Section 3.1; true robot and nominal model alike, scenario key
# handle_length_m). Identified with the whole-campaign fit (the default
# method) and, for comparison, the paper's per-joint direct fit.
#
# Plant step: the A/D period must be a whole number of plant steps and the
# analog filter's step is the plant step, so every design point runs the
# plant at 0.5 ms (an ASSUMPTION: half the default step, so both rates are
# exact).
#
# Cost: 8 design points x 4 trials. A quick-hard trial, simulated at 0.5 ms
# and identified by both methods, costs well under a minute of one core, so
# the 32 trials take some 10-20 min on 2 workers (an estimate): 4 trials a point keep the study well under 30 min on a
# shared 2-core machine. The full-protocol version (the paper's 1 degree steps over 150 degrees, 3 s settle, 3
# dynamic cycles: about 4,100 simulated s a trial, some 40 times the cost)
# is the same study on the default scenario, e.g.
#   triadcal study --study design --scenario default --trials 10 ...
# (--scenario and --trials override this file's).
scenario: quick-hard
trials: 4
methods: [campaign, direct]
seed: 0
set:
  plant_time_step_s: 0.0005
  ad.filter_period: 0.0005
vary:
  triad.preset: [qa700, qa3000]
  ad.sample_period: [0.002, 0.0005]
  handle_length_m: [0.4, 0.9]
