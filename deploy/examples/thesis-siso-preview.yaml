# The thesis process (8.78) with setpoint preview and a soft output limit: the controller sees
# the setpoint schedule N2 samples ahead and moves before each step; y_max = 1.2 caps the
# predicted output (exact L1 penalty), so the step to 1.5 at k = 80 is refused softly: y rests
# at the limit. Input rate limit |du| <= 0.3 holds always.
# Run:  armpc simulate deploy/examples/thesis-siso-preview.yaml --csv preview.csv
description: "Thesis (8.78), preview of the setpoint schedule, soft y_max 1.2, |du| <= 0.3"
sample_time: 1.0
samples: 160

plant:
  transfer_function:
    num_s: [1]
    den_s: [15, 23, 9, 1]

model:
  transfer_function: same_as_plant
  mu: 10
  n: 3

controllers:
  - id: preview
    prediction_horizon: 10
    control_horizon: 2
    move_weight: 0.1

reference_preview: true

limits:
  du_min: -0.3
  du_max: 0.3
  y_max: 1.2
  y_max_weight: 1e5

setpoint:
  - {k: 20, r: 1.0}
  - {k: 80, r: 1.5}           # above y_max: held at the limit
