# Section III-B, Fig. 8: the disturbance delta_3 = sin(2 pi 0.75 t) on joint 3 alone.
description: "Paper III-B / Fig. 8: delta_3 = sin(2 pi 0.75 t) on joint 3 only"
duration_s: 16.0
transient_s: 2.0
sim:
  disturbance_amplitude: [0.0, 0.0, 1.0, 0.0]
  disturbance_enabled: [false, false, true, false]
trajectory: {}
claims:
  joint_error_max_rad: 0.01
  ee_error_max_m: 0.01
