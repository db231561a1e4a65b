# Plant side of line 2 (service-line2.yaml): Wood-Berry 2x2 scaled 1/5, setpoint steps on both
# outputs, 150 samples of 0.2 s = 30 s.
sample_time: 0.2
samples: 150
seed: 12
plant:
  transfer_function:
    - - {num_s: [12.8], den_s: [3.34, 1], delay: 1}
      - {num_s: [-18.9], den_s: [4.2, 1], delay: 3}
    - - {num_s: [6.6], den_s: [2.18, 1], delay: 7}
      - {num_s: [-19.4], den_s: [2.88, 1], delay: 3}
model: {transfer_function: same_as_plant, mu: 26, n: auto}
controllers:
  - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
  - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
limits: {du_min: -0.5, du_max: 0.5}
setpoint:
  - {k: 5, r: [1.0, 0.0]}
  - {k: 75, r: [1.0, 0.5]}
noise:
  - {output: 1, variance: 0.0001}
  - {output: 2, variance: 0.0001}
