# The README's quickstart: one loop, the thesis plant (8.78), two controllers blended by alpha.
loops:
  - loop_id: quickstart
    description: "Thesis plant (8.78), mu 10, n 3; M = 1 (alpha 0) vs M = 2 (alpha 1)"
    sample_time: 1.0
    model:
      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}   # (s+1)(3s+1)(5s+1), ZOH at Ts
      mu: 10
      n: 3
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.1}
    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
    alpha: 0.0
    setpoint: 1.0
