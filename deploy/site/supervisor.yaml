# /etc/armpc/supervisor.yaml: alpha schedule of the supervisor host (seconds after it starts).
# Line 1's pair is certified 'switching' (any alpha); line 2's blends are not checked.
entries:
  - {at: 4.0, loop: line1, alpha: 1.0}
  - {at: 4.0, loop: line2, alpha: 0.5}
  - {at: 22.0, loop: line1, alpha: 0.0}
  - {at: 22.0, loop: line2, alpha: 1.0}
