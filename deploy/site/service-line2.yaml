# /etc/armpc/service-line2.yaml: the loops of MPC host 2 (scale-out: MPC host 1 runs
# service-line1.yaml; a loop id belongs to exactly one of them).
# Line 2: the Wood-Berry column 2x2 with its time constants scaled by 1/5, Ts = 0.2 s.
loops:
  - loop_id: line2
    description: "Line 2 Wood-Berry 2x2 (scaled 1/5), move_weight 10 (alpha 0) and 1 (alpha 1)"
    sample_time: 0.2
    input_names: [reflux, steam]
    output_names: [top, bottom]
    model:
      transfer_function:
        - - {num_s: [12.8], den_s: [3.34, 1], delay: 1}
          - {num_s: [-18.9], den_s: [4.2, 1], delay: 3}
        - - {num_s: [6.6], den_s: [2.18, 1], delay: 7}
          - {num_s: [-19.4], den_s: [2.88, 1], delay: 3}
      mu: 26
      n: auto
    controllers:
      - {id: conservative, prediction_horizon: 30, control_horizon: 5, move_weight: 10}
      - {id: aggressive, prediction_horizon: 30, control_horizon: 5, move_weight: 1}
    limits: {du_min: -0.5, du_max: 0.5}
    alpha: 0.0
    timeouts: {max_sample_age: 2.0, hold_after_missing: 10}
    # Certified 'frozen' (docs/mathematics.md "Stability certificates"): the blend moves 73 of
    # the 86 closed-loop states through a change of rank 2 (two inputs), and the exact segment
    # test on that rank-2 change proves every constant alpha stable; a new alpha is approached
    # at the slowly-varying rate limit. An SDP ('switching') of that size takes minutes.
    certification: {require: frozen}
