# Beyond the paper: each command applied one control period (2 ms) after it arrives.
description: "2 ms command delay (one control period)"
duration_s: 16.0
transient_s: 2.0
sim:
  command_delay_steps: 1
trajectory: {}
claims: {}
