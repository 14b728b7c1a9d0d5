# Section III-A of the paper: the tool-point circle, no disturbance.
description: "Paper III-A: tool-point circle, no external disturbance"
duration_s: 16.0          # two periods of the 0.125 Hz circle
transient_s: 2.0          # metrics after this time (the start blend ends before it)
sim: {}
trajectory: {}
claims:                   # what the paper reports, compared with what was measured
  joint_error_max_rad: 0.01
  ee_error_max_pct: 3.0
