# /etc/armpc/supervisor.yaml: alpha schedule of the supervisor host (seconds after it starts).
# Line 1's pair is certified 'switching' (any alpha: it steps); line 2's is certified 'frozen'
# (every constant alpha), so the service ramps it at 0.00827 per sample (0.0414 per second at
# Ts 0.2 s): 0 -> 0.5 takes about 12 s, 0.5 -> 0.3 about 5 s.
entries:
  - {at: 4.0, loop: line1, alpha: 1.0}
  - {at: 4.0, loop: line2, alpha: 0.5}
  - {at: 20.0, loop: line2, alpha: 0.3}
  - {at: 22.0, loop: line1, alpha: 0.0}
