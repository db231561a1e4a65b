# Wood-Berry distillation column (Wood and Berry, 1973), sampled at Ts = 1 min:
#   y1 top composition, y2 bottom composition; u1 reflux flow, u2 steam flow.
# Two controllers: conservative (alpha = 0) and aggressive (alpha = 1), blended on a schedule.
# Run:  armpc simulate deploy/examples/mimo-2x2.yaml --csv mimo-2x2.csv
description: "Wood-Berry column 2x2, Ts = 1, mu = 26, n auto, N2 = 30, M = 5; alpha 0 -> 1 at k = 150"
sample_time: 1.0
samples: 300

plant:
  transfer_function:
    - - {num_s: [12.8], den_s: [16.7, 1], dead_time: 1}
      - {num_s: [-18.9], den_s: [21.0, 1], dead_time: 3}
    - - {num_s: [6.6], den_s: [10.9, 1], dead_time: 7}
      - {num_s: [-19.4], den_s: [14.4, 1], dead_time: 3}

model:
  transfer_function: same_as_plant
  mu: 26
  n: auto                       # the smallest residual order of the exact form

controllers:
  - id: conservative
    prediction_horizon: 30
    control_horizon: 5
    move_weight: 10
  - id: aggressive
    prediction_horizon: 30
    control_horizon: 5
    move_weight: 1

limits:
  du_max: 0.5                   # per input and sample, both inputs
  du_min: -0.5

alpha:
  - {k: 0, value: 0.0}          # conservative for the first two steps
  - {k: 150, value: 1.0}        # aggressive from k = 150

setpoint:
  - {k: 10, r: [1.0, 0.0]}
  - {k: 80, r: [1.0, -1.0]}
  - {k: 160, r: [0.5, -1.0]}
  - {k: 230, r: [0.5, 0.0]}

cost_input_weight: 0
