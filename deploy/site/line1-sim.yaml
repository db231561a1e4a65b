# Plant side of line 1 (service-line1.yaml): the plant, its setpoint steps and a disturbance,
# 150 samples of 0.2 s = 30 s. The controllers and limits are the service's (for `armpc simulate`).
sample_time: 0.2
samples: 150
seed: 11
plant:
  transfer_function: {num_s: [1], den_s: [0.12, 0.92, 1.8, 1]}
model: {transfer_function: same_as_plant, mu: 10, n: 3}
controllers:
  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.05}
limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
setpoint:
  - {k: 5, r: 1.0}
  - {k: 90, r: 0.5}
disturbances:
  - {shape: step, output: 1, start: 100, amplitude: 0.2}
noise:
  - {output: 1, variance: 0.0001}
