# /etc/armpc/plant.yaml: the plant gateway host drives both lines in real time (one
# Measurement every Ts, the Move that answers it applied before the next sample, the input held
# otherwise). Simulation files are relative to this file; traces go to the unit's StateDirectory.
mode: realtime
loops:
  - {loop_id: line1, simulation: line1-sim.yaml, csv: /var/lib/armpc-plant/line1.csv}
  - {loop_id: line2, simulation: line2-sim.yaml, csv: /var/lib/armpc-plant/line2.csv}
