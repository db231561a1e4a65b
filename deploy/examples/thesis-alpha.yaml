# Thesis Example 11.1 (Figures 11.4-11.6): the third-order process (8.78) under two ARM-MPC
# controllers that differ only in the control horizon, M = 1 (alpha = 0) and M = 2 (alpha = 1);
# mu = 10, n = 3, N2 = 10, lambda = 0, Q = 1. As alpha rises the control gets stronger and the
# response faster (performance against the LQG benchmark, Figure 11.5) while the robustness
# bound falls (Figure 11.6). Run:
#   armpc analyze deploy/examples/thesis-alpha.yaml --out analysis-thesis-alpha
#   armpc tune deploy/examples/thesis-alpha.yaml --target min-cost --max-var-du 5
description: "Thesis Example 11.1: (8.78), mu = 10, n = 3, N2 = 10, alpha between M = 1 and M = 2"
sample_time: 1.0
samples: 100

plant:
  transfer_function:          # continuous, discretized by zero-order hold at sample_time
    num_s: [1]
    den_s: [15, 23, 9, 1]     # (s+1)(3s+1)(5s+1)

model:
  transfer_function: same_as_plant
  mu: 10
  n: 3

controllers:
  - id: M1
    prediction_horizon: 10
    control_horizon: 1
    output_weight: 1
    move_weight: 0
  - id: M2
    prediction_horizon: 10
    control_horizon: 2
    output_weight: 1
    move_weight: 0

alpha: 0.5                    # for `armpc simulate`; analyze and tune sweep or search it

setpoint:
  - {k: 10, r: 1.0}

cost_input_weight: 0          # lambda of the performance cost J (6.35)
