# /etc/armpc/supervisor.yaml: alpha schedule of the supervisor host (seconds after it starts).
# Line 1 may only switch between its certified limits; line 2 blends.
entries:
  - {at: 4.0, loop: line1, alpha: 1.0}
  - {at: 4.0, loop: line2, alpha: 0.5}
  - {at: 22.0, loop: line1, alpha: 0.0}
  - {at: 22.0, loop: line2, alpha: 1.0}
