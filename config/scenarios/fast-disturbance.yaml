# Beyond the paper: the paper's disturbance at 5 Hz instead of 0.75 Hz, on joints 1-3.
description: "delta_k = sin(2 pi 5 t) on joints 1-3 (a faster disturbance)"
duration_s: 16.0
transient_s: 2.0
sim:
  disturbance_amplitude: [1.0, 1.0, 1.0, 0.0]
  disturbance_frequency: [5.0, 5.0, 5.0, 5.0]
  disturbance_enabled: [true, true, true, false]
trajectory: {}
claims: {}
