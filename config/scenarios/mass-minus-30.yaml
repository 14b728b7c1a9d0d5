# Beyond the paper: every link 30 % lighter than the model the gains were derived on.
description: "-30 % link mass and inertia mismatch"
duration_s: 16.0
transient_s: 2.0
sim:
  mass_scale: 0.7
trajectory: {}
claims: {}
