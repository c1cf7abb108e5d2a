# The paper's protocol (Canepa et al., Section 5) on the paper's rig: its
# QA700 triad (Table 1, axes machined to 0.05 mrad, Section 4), held joints
# fed the exact coupling torque. Static test in 1 degree steps over up to
# 150 degrees (3 s settle, 1 s collect), dynamic test eq. 11 with
# f0 = 0.5 Hz and theta_s up to 150 degrees, 3 cycles.
name: paper
true_robot_seed: 1
triad:
  preset: qa700-paper
  instance_seed: 0
coupling_feedforward_fraction: 1.0
# The rig as the paper comparison was first run: joints held at the middle
# of their reference counts.
held_within_count: middle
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
