# Plant side of loop demo-siso (deploy/demo.sh): the thesis plant (8.78), setpoint steps and a
# disturbance. No alpha schedule here: armpc-supervisor switches alpha (demo-supervisor.yaml).
# Time constants scaled by 1/20 at Ts = 0.05 s: in samples the same discrete plant as at Ts = 1.
sample_time: 0.05
samples: 400
seed: 7
plant:
  transfer_function: {num_s: [1], den_s: [0.001875, 0.0575, 0.45, 1]}
model: {transfer_function: same_as_plant, mu: 10, n: 3}
controllers:
  - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
  - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.05}
limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
setpoint:
  - {k: 10, r: 1.0}
  - {k: 70, r: 0.5}
  - {k: 140, r: 1.0}
  - {k: 210, r: 0.5}
  - {k: 280, r: 1.0}
disturbances:
  - {shape: step, output: 1, start: 340, amplitude: 0.3}
noise:
  - {output: 1, variance: 0.0001}
