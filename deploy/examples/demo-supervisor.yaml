# armpc-supervisor schedule for deploy/demo.sh: alpha 0 -> 0.5 -> 1 on both loops (seconds after
# the supervisor starts; the plants run 400 samples of 0.05 s = 20 s in real time).
entries:
  - {at: 7.0, loop: demo-siso, alpha: 0.5}
  - {at: 7.0, loop: demo-2x2, alpha: 0.5}
  - {at: 13.0, loop: demo-siso, alpha: 1.0}
  - {at: 13.0, loop: demo-2x2, alpha: 1.0}
