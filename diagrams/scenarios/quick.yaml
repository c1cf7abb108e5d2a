# The paper's rig (scenario paper) with short tests, for tests and smoke
# runs: a few static steps of 10 degrees (0.6 s ramps, 1.5 s settle, 0.5 s
# collect) and one dynamic cycle.
name: quick
true_robot_seed: 1
triad:
  preset: qa700-paper
  instance_seed: 0
coupling_feedforward_fraction: 1.0
static:
  step_deg: 10.0
  max_span_deg: 150.0
  settle_s: 1.5
  collect_s: 0.5
  max_steps: 8
  move_s: 0.6
dynamic:
  frequency_hz: 0.5
  max_span_deg: 150.0
  cycles: 1
  rest_before_s: 0.5
  rest_after_s: 1.0
seed: 0
