# A training set of drawn twins: what a user does not know about their arm (config/robustness/default.yaml:
# masses, payload, friction, encoder noise, command delay, disturbances, the twin's assumptions), 24 twins
# drawn with seed 7, not the file's 2026, so that scripts/robustness scores twins the tuner never saw.
# ./scripts/tune --train config/tuning/train_twins.yaml: the objectives are the worst of the 24.
twins: {draws: robustness/default.yaml, seed: 7, n: 24}
duration_s: 10.0   # as the robustness file's: 2 s blend + one full turn of the 8 s circle
transient_s: 2.0
