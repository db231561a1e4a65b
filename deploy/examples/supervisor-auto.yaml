# armpc-supervisor auto: the fail-safe policy for the demo loops (deploy/examples/demo-loops.yaml).
#   armpc-supervisor auto --config deploy/examples/supervisor-auto.yaml
# Flags given on the command line (--residual-enter 0.1, --loop ID, ...) override this file.
loops: [demo-siso, demo-2x2]
failsafe: false          # true: three-controller loop, alpha is the fail-safe weight (nominal 0, safe 1)
nominal_alpha: 1.0       # calm: the aggressive controller
safe_alpha: 0.0          # alarm: the conservative controller
low: 0                   # controller pair the alpha blends
high: 1
residual_enter: 0.05     # alarm when Status prediction_residual (RMS of y(k) - y(k|k-1)) exceeds this
residual_leave: 0.02     # ... and calm needs it below this (hysteresis band in between)
saturation_enter: 0.5    # alarm when the share of recent intervals with an input on a limit exceeds this
saturation_leave: 0.2
calm_time: 5.0           # seconds of calm (both figures below their leave thresholds) before returning
max_rate: 0.2            # largest |d alpha / dt| per second, on the Tuning stamps
min_step: 0.02           # smallest alpha change worth a Tuning (the last step onto the target excepted)
period: 0.1              # seconds between evaluations
duration: 0              # seconds to run; 0 until SIGINT / SIGTERM
