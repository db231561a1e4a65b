# The tutorial's plant (docs/tutorial.md): the thesis process (8.78) with measurement noise,
# as armpc-plant simulates it: open loop under a test signal (--open-loop), then in lock-step
# with the service (its setpoint schedule published). The model and controller keys are what a
# simulation file needs; armpc-plant uses the plant, the noise and the schedules.
description: "Tutorial plant: 1/((s+1)(3s+1)(5s+1)), Ts = 1, noise sd 0.01"
sample_time: 1.0
samples: 120
seed: 7

plant:
  transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}

noise:
  - {output: 1, variance: 1.0e-4}

model: {transfer_function: same_as_plant, mu: 10, n: 3}

controllers:
  - {id: c, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}

setpoint:
  - {k: 10, r: 1.0}
