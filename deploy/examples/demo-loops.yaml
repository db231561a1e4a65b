# Networked demo (deploy/demo.sh): one armpc-service with two loops.
# Both plants have their time constants scaled by 1/20 and run at Ts = 0.05 s instead of 1: in
# samples the discrete models are those of thesis-siso.yaml ((8.78), Ts = 1) and mimo-2x2.yaml
# (Wood-Berry, Ts = 1 min), so the real-time demo takes 20 s.
loops:
  - loop_id: demo-siso
    description: "Thesis plant (8.78) 1/((s+1)(3s+1)(5s+1)), mu 10, n 3; M = 1 (alpha 0) vs M = 2 (alpha 1)"
    sample_time: 0.05
    model:
      transfer_function: {num_s: [1], den_s: [0.001875, 0.0575, 0.45, 1]}
      mu: 10
      n: 3
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.05}
    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
    alpha: 0.0
    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}
    # certification.require defaults to frozen; this pair is certified 'switching' (a common
    # quadratic Lyapunov function), so the supervisor's alpha 0.5 is applied at once.

  - loop_id: demo-2x2
    description: "Wood-Berry column 2x2, mu 26, n auto; move_weight 10 (alpha 0) vs 1 (alpha 1)"
    sample_time: 0.05
    input_names: [reflux, steam]
    output_names: [top, bottom]
    model:
      transfer_function:
        - - {num_s: [12.8], den_s: [0.835, 1], delay: 1}
          - {num_s: [-18.9], den_s: [1.05, 1], delay: 3}
        - - {num_s: [6.6], den_s: [0.545, 1], delay: 7}
          - {num_s: [-19.4], den_s: [0.72, 1], delay: 3}
      mu: 26
      n: auto
    controllers:
      - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
      - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
    limits: {du_min: -0.5, du_max: 0.5}
    alpha: 0.0
    timeouts: {max_sample_age: 1.0, hold_after_missing: 20}
    # Certified 'frozen' (docs/mathematics.md "Stability certificates"): the blend moves 73 of
    # the 86 closed-loop states through a change of rank 2 (two inputs), and the exact segment
    # test on that rank-2 change proves every constant alpha stable; a new alpha is approached
    # at the slowly-varying rate limit. An SDP ('switching') of that size takes minutes.
    certification: {require: frozen}
