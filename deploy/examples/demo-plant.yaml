# armpc-plant for deploy/demo.sh: both loops of demo-loops.yaml, in real time (Ts = 0.05 s, 400 samples = 20 s).
mode: realtime
timeout: 5.0                 # lock-step only
loops:
  - {loop_id: demo-siso, simulation: demo-siso.yaml, csv: demo-siso.csv, samples: 400}
  - {loop_id: demo-2x2, simulation: demo-2x2.yaml, csv: demo-2x2.csv, samples: 400}
