# Thesis examples 6.1 / 8.1: the third-order process (8.78) under ARM-MPC with a type-I
# disturbance model. Run:  armpc simulate deploy/examples/thesis-siso.yaml --csv thesis-siso.csv
description: "Thesis (8.78): 1/((s+1)(3s+1)(5s+1)), Ts = 1, ARM-MPC mu = 10, n = 3, N2 = 10, M = 1"
sample_time: 1.0
samples: 200

plant:
  transfer_function:          # continuous, discretized by zero-order hold at sample_time
    num_s: [1]
    den_s: [15, 23, 9, 1]     # (s+1)(3s+1)(5s+1)

model:
  transfer_function: same_as_plant   # exact ARMarkov form of the plant
  mu: 10
  n: 3

controllers:
  - id: armpc
    prediction_horizon: 10    # N2
    control_horizon: 1        # M
    output_weight: 1          # Q = I
    move_weight: 0            # lambda = 0

setpoint:
  - {k: 10, r: 1.0}
  - {k: 50, r: 0.5}

disturbances:
  - {shape: step, output: 1, start: 100, amplitude: 1.0}

cost_input_weight: 0          # lambda of the performance cost J (6.35)
