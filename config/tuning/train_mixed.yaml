# The noisy training set (train_noisy.yaml) and six drawn twins (train_twins.yaml's first six: seed 7, not
# scripts/robustness' 2026), so that one study sees the named scenarios, encoder noise up to 3 counts and
# the spread of arms a user does not know. Used for the internal-model filter and its PID (docs/tuning.md):
#   ./scripts/tune --controller pid --train config/tuning/train_mixed.yaml --base twins_robust.yaml ...
#   ./scripts/tune --controller tone --train config/tuning/train_mixed.yaml --base tone_robust.yaml --against ...
scenarios: [nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance,
            command-delay]
noisy: {nominal: [0.5, 1.0, 3.0]}
twins: {draws: robustness/default.yaml, seed: 7, n: 6}
duration_s: 10.0   # 2 s blend + one full turn of the 8 s circle
transient_s: 2.0
