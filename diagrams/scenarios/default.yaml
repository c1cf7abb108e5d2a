# The paper's protocol (Canepa et al., Section 5) on the Sarcos-like true
# robot, with a rig harder than the paper's: a QA700 triad whose sensors keep
# their own 1-2 mrad misalignment and cross-axis second-order terms
# (triadcal.systems.triaxial_accelerometer_params.qa700), and held joints fed 94 % of
# their dynamic coupling torque, so they deflect by up to about 20 counts.
# Static test in 1 degree steps over up to 150 degrees (3 s settle, 1 s
# collect), dynamic test eq. 11 with f0 = 0.5 Hz and theta_s up to 150
# degrees, 3 cycles. The paper's own rig: scenario paper.
name: default
true_robot_seed: 1
triad:
  preset: qa700
  instance_seed: 0
coupling_feedforward_fraction: 0.94
static:
  step_deg: 1.0
  max_span_deg: 150.0
  settle_s: 3.0
  collect_s: 1.0
dynamic:
  frequency_hz: 0.5
  max_span_deg: 150.0
  cycles: 3
seed: 0
