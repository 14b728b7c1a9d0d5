# Section III-B, Fig. 8: the disturbance delta_1 = sin(2 pi 0.75 t) on joint 1 alone.
description: "Paper III-B / Fig. 8: delta_1 = sin(2 pi 0.75 t) on joint 1 only"
duration_s: 16.0
transient_s: 2.0
sim:
  disturbance_amplitude: [1.0, 0.0, 0.0, 0.0]
  disturbance_enabled: [true, false, false, false]
trajectory: {}
claims:
  joint_error_max_rad: 0.01
  ee_error_max_m: 0.01
