# The thesis process (8.78) with input limits |du| <= 0.2 and 0 <= u <= 1.5, two
# controllers blended by alpha: every interval each controller solves its constrained move
# problem (shortcut, active set, Ipopt, NLopt, clip) and the service applies the blend.
# Run:  armpc simulate deploy/examples/thesis-siso-constrained.yaml --csv constrained.csv
description: "Thesis (8.78) under |du| <= 0.2, 0 <= u <= 1.5; alpha 0 -> 0.6 -> 1"
sample_time: 1.0
samples: 300

plant:
  transfer_function:
    num_s: [1]
    den_s: [15, 23, 9, 1]

model:
  transfer_function: same_as_plant
  mu: 10
  n: 3

controllers:
  - id: conservative
    prediction_horizon: 10
    control_horizon: 1
    steady_state_weight: 1.0
  - id: aggressive
    prediction_horizon: 10
    control_horizon: 3

limits:
  du_min: -0.2
  du_max: 0.2
  u_min: 0.0
  u_max: 1.5

alpha:
  - {k: 0, value: 0.0}
  - {k: 40, value: 0.6}
  - {k: 200, value: 1.0}

setpoint:
  - {k: 10, r: 1.0}
  - {k: 80, r: 2.0}           # not reachable: u rests on u_max = 1.5
  - {k: 160, r: 0.5}

disturbances:
  - {shape: step, output: 1, start: 230, amplitude: 0.3}
