# The soak loop (deploy/soak.sh): the thesis process (8.78) under |du| <= 0.2, 0 <= u <= 1.5, two
# controllers blended by alpha. The soak driver simulates the same plant (transfer_function).
loops:
  - loop_id: soak
    sample_time: 1.0
    model:
      transfer_function: {num_s: [1], den_s: [15, 23, 9, 1]}
      mu: 10
      n: auto
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: [1.0]}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 3, move_weight: [0.05]}
    limits: {du_min: -0.2, du_max: 0.2, u_min: 0.0, u_max: 1.5}
    # Lock-step runs far faster than Ts: the age limit (2 s) only catches the injected stale stamps.
    timeouts: {max_sample_age: 2.0, hold_after_missing: 3}
    certification: {require: false}
