# Beyond the paper: Gaussian encoder noise of 2 counts (std) before the 12-bit quantisation.
description: "Encoder noise, std 3.07e-3 rad (2 counts), seeded"
duration_s: 16.0
transient_s: 2.0
sim:
  encoder_noise_std: 0.00307
  seed: 1
trajectory: {}
claims: {}
