# /etc/armpc/service-line1.yaml: the loops of MPC host 1 (scale-out: MPC host 2 runs
# service-line2.yaml; a loop id belongs to exactly one of them).
# Line 1: the thesis plant (8.78) 1/((s+1)(3s+1)(5s+1)) with its time constants scaled by 1/5,
# sampled at Ts = 0.2 s (in samples the discrete plant of thesis-siso.yaml at Ts = 1).
loops:
  - loop_id: line1
    description: "Line 1 SISO (thesis 8.78 scaled 1/5), M = 1 (alpha 0) and M = 2 (alpha 1)"
    sample_time: 0.2
    model:
      transfer_function: {num_s: [1], den_s: [0.12, 0.92, 1.8, 1]}
      mu: 10
      n: 3
    controllers:
      - {id: conservative, prediction_horizon: 10, control_horizon: 1, move_weight: 1.0}
      - {id: aggressive, prediction_horizon: 10, control_horizon: 2, move_weight: 0.05}
    limits: {du_min: -0.5, du_max: 0.5, u_min: -5, u_max: 5}
    alpha: 0.0
    # A plant that stops reporting for 10 samples puts the loop on hold (no new moves).
    timeouts: {max_sample_age: 2.0, hold_after_missing: 10}
    # Blends need a 'switching' certificate (a common Lyapunov function: any alpha(k)); this
    # pair has one. `armpc-service --check-config` shows the certificate.
    certification: {require: switching}
