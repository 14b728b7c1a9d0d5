# Section III-B: delta_k = sin(2 pi 0.75 t) added to the control signal of joints 1-3 at once.
description: "Paper III-B: delta_k = sin(2 pi 0.75 t) on joints 1, 2 and 3"
duration_s: 16.0
transient_s: 2.0
sim:
  disturbance_amplitude: [1.0, 1.0, 1.0, 0.0]
  disturbance_frequency: [0.75, 0.75, 0.75, 0.75]
  disturbance_phase: [0.0, 0.0, 0.0, 0.0]
  disturbance_enabled: [true, true, true, false]
trajectory: {}
claims:
  joint_error_max_rad: 0.01
  ee_error_max_m: 0.01
