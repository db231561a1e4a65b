# Measured-disturbance feed-forward on the thesis process (8.78): a feed disturbance d, measured,
# reaches the output through 0.8/((2s+1)(4s+1)); it steps at k = 40 and back at k = 120. The
# model carries d's blocks, so the controller acts as d moves, before y shows it. `armpc
# simulate` runs the same d twice, with and without the feed-forward, and prints J of both.
# Run:  armpc simulate deploy/examples/thesis-siso-feed-forward.yaml --csv feed-forward.csv
description: "Thesis (8.78) with a measured disturbance: ARM-MPC mu = 10, N2 = 15, M = 3, lambda = 0.1, |du| <= 0.5"
sample_time: 1.0
samples: 200

plant:
  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}   # (s+1)(3s+1)(5s+1)

model:
  transfer_function: same_as_plant
  mu: 10
  n: auto
  disturbance_transfer_function: {num_s: [0.8], den_s: [8, 6, 1]}   # d -> y, (2s+1)(4s+1)

controllers:
  - {id: armpc, prediction_horizon: 15, control_horizon: 3, move_weight: 0.1}

limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}

setpoint: 0.0

measured_disturbances:          # the plant's path from d is the model's (disturbance_transfer_function)
  schedule:
    - {shape: step, disturbance: 1, start: 40, amplitude: 1.0}
    - {shape: step, disturbance: 1, start: 120, amplitude: -1.0}

cost_input_weight: 0
