# Loop definitions for armpc-service: one entry per loop, keyed by loop_id.
# docs/configuration.md lists every key.
loops:
  - loop_id: thesis-siso
    description: "Thesis plant (8.78) from its model file; conservative and aggressive tuning"
    sample_time: 1.0
    model:
      model_file: thesis-model.yaml      # relative to this file; written by write_model_file
    controllers:
      - id: conservative
        prediction_horizon: 10
        control_horizon: 1
        move_weight: 1.0
      - id: aggressive
        prediction_horizon: 10
        control_horizon: 2
        move_weight: 0.1
    limits:
      du_min: -0.5
      du_max: 0.5
      u_min: -5
      u_max: 5
    alpha: 0.0
    setpoint: 1.0                        # r from the first interval until a Setpoint sample replaces it
    measurement_range:                   # sensor span and actuator travel: a sample outside is refused
      y_min: -20
      y_max: 20
      u_applied_min: -6                  # a little wider than u_min/u_max
      u_applied_max: 6
    timeouts:
      max_sample_age: 2.0                # seconds
      hold_after_missing: 2              # samples
    certification:
      require: switching                 # a common Lyapunov function: any alpha(k) (README)

  - loop_id: wood-berry
    description: "Wood-Berry column, exact model from its transfer functions"
    sample_time: 1.0
    input_names: [reflux, steam]
    output_names: [top, bottom]
    model:
      transfer_function:
        - - {num_s: [12.8], den_s: [16.7, 1], dead_time: 1}
          - {num_s: [-18.9], den_s: [21.0, 1], dead_time: 3}
        - - {num_s: [6.6], den_s: [10.9, 1], dead_time: 7}
          - {num_s: [-19.4], den_s: [14.4, 1], dead_time: 3}
      mu: 26
      n: auto
    controllers:
      - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
      - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
      - {id: failsafe, prediction_horizon: 30, control_horizon: 1, move_weight: 50}
    limits:
      du_min: [-0.5, -0.5]
      du_max: [0.5, 0.5]
      u_min: -.inf
      u_max: .inf
    alpha: 0.5
    failsafe: 0.0
    # Certified 'frozen' (docs/mathematics.md "Stability certificates"): every constant blend
    # of the three controllers is stable (the exact segment test on each pair, through its
    # rank-2 change, and the surface's edges), and alpha ramps at the slowly-varying rate limit.
    # 'switching' is out of reach at start-up: the blend moves 48 of the 86 closed-loop states
    # and an SDP of that size takes minutes.
    certification:
      require: frozen
