# Plant side of loop demo-2x2 (deploy/demo.sh): Wood-Berry column, setpoint steps, a disturbance.
sample_time: 0.05
# Time constants scaled by 1/20 at Ts = 0.05 s: in samples the same discrete plant as at Ts = 1.
samples: 400
seed: 11
plant:
  transfer_function:
    - - {num_s: [12.8], den_s: [0.835, 1], delay: 1}
      - {num_s: [-18.9], den_s: [1.05, 1], delay: 3}
    - - {num_s: [6.6], den_s: [0.545, 1], delay: 7}
      - {num_s: [-19.4], den_s: [0.72, 1], delay: 3}
model: {transfer_function: same_as_plant, mu: 26, n: auto}
controllers:
  - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
  - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
limits: {du_min: -0.5, du_max: 0.5}
setpoint:
  - {k: 10, r: [1.0, 0.0]}
  - {k: 80, r: [1.0, -1.0]}
  - {k: 150, r: [0.5, -1.0]}
  - {k: 220, r: [0.5, 0.0]}
  - {k: 290, r: [1.0, 0.0]}
disturbances:
  - {shape: step, output: 2, start: 350, amplitude: 0.3}
