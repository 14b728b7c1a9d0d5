# Training set of ./scripts/tune: a trial's gains are scored on every one of these scenarios
# (config/scenarios/), and the objectives are the worst case over them.
scenarios: [nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance,
            command-delay]
duration_s: 10.0   # 2 s blend + one full turn of the 8 s circle
transient_s: 2.0
