# The paper's simulation (Canepa et al., Section 4): ten trials of the
# whole protocol on the paper's rig (the `paper` scenario: its QA700 triad,
# held joints fed the exact coupling torque), identified with the paper's two
# centre-of-rotation methods, with the direct fit and with the whole-campaign
# fit (the default method, for comparison). Every trial draws its
# own noise, triad instance and true robot errors from the study seed.
scenario: paper
trials: 10
methods: [double-integration, encoder-velocity, direct, campaign]
seed: 0
