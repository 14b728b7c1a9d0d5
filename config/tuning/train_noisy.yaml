# A training set with noise at every level of the noise study (docs/noise.md): config/tuning/train.yaml
# (encoder-noise is the nominal circle at 2 counts) plus the nominal circle at 0.5, 1 and 3 counts
# (`noisy`: a scenario again at each level, seed 1). ./scripts/tune --train config/tuning/train_noisy.yaml
scenarios: [nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance,
            command-delay]
noisy: {nominal: [0.5, 1.0, 3.0]}
duration_s: 10.0   # 2 s blend + one full turn of the 8 s circle
transient_s: 2.0
