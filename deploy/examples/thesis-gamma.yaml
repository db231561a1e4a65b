# Thesis Example 11.2 (Table 11.1, Figure 11.7): the non-minimum-phase process (11.31),
#   P(z) = (0.0077 z^-3 + 0.0212 z^-4 + 0.0036 z^-5) / (1 - 1.9031 z^-1 + 1.1514 z^-2 - 0.2158 z^-3),
# under ARM-MPC with mu = 10, n = 3, N2 = 5, M = 1, control weighting 0, output weighting 1, and
# steady-state weighting gamma_inf swept. An exact ARMarkov form of (11.31) needs n >= 5, so the
# n = 3 model is identified from open-loop data of (11.31), as the thesis does:
#   armpc identify thesis-11-31-prbs.csv --inputs u1 --outputs y1 --mu 10 --n 3 --out thesis-11-31-model.yaml
# Run:
#   armpc analyze deploy/examples/thesis-gamma.yaml --steady-state-weights 0,0.2,0.5,1
description: "Thesis Example 11.2: (11.31), identified mu = 10, n = 3 model, N2 = 5, M = 1, lambda = 0"
sample_time: 1.0
samples: 100

plant:
  transfer_function: {num: [0.0077, 0.0212, 0.0036], den: [1, -1.9031, 1.1514, -0.2158], delay: 3}

model:
  model_file: thesis-11-31-model.yaml

controllers:
  - id: G0
    prediction_horizon: 5     # N2
    control_horizon: 1        # M
    output_weight: 1
    move_weight: 0
    steady_state_weight: 0    # gamma_inf; --steady-state-weights redesigns this controller

setpoint:
  - {k: 10, r: 1.0}

disturbances:
  - {shape: step, output: 1, start: 50, amplitude: 1.0}   # "at sampling time 50 a step disturbance"

cost_input_weight: 0          # lambda of the performance cost J (6.35)
