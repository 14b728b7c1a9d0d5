# Monte-Carlo over uncertain twins (./scripts/robustness): what a user does not know about their arm.
# Each key is a sim parameter (the names of config/qarm_sim.yaml, as in a scenario's `sim:`),
# drawn per twin as one of
#   {uniform: [low, high]}      a float, uniform on [low, high]
#   {integers: [low, high]}     an integer, uniform on low..high (both included)
#   {value: X}                  fixed
# with `per_joint: true` drawing one value per joint (4; then low and high may each be a list of 4,
# one bound per joint). Twin i draws from its own stream
# (seed, i): the same twin whatever N, the chunking or the number of workers.
# Ranges: the scenario set's (config/scenarios/), with the paper's disturbance at the top of its range.
seed: 2026
duration_s: 10.0     # 2 s blend + one full turn of the 8 s circle
transient_s: 2.0
chunk: 16            # twins per unit of work (one run_sweep)
claims:              # the paper's, section III-B
  joint_error_max_rad: 0.01
  ee_error_max_m: 0.01
draw:
  mass_scale: {uniform: [0.7, 1.3]}             # mass-minus-30 .. mass-plus-30
  payload_mass: {uniform: [0.0, 0.35]}          # up to the rated payload (payload.yaml)
  coulomb_scale: {uniform: [0.5, 1.5], per_joint: true}
  viscous_scale: {uniform: [0.5, 1.5], per_joint: true}
  encoder_noise_std: {uniform: [0.0, 0.00307]}  # up to 2 counts (encoder-noise.yaml)
  command_delay_steps: {integers: [0, 1]}       # up to one period (command-delay.yaml)
  disturbance_amplitude: {uniform: [0.0, 1.0], per_joint: true}   # the paper's amplitude 1 at most
  disturbance_frequency: {uniform: [0.25, 5.0], per_joint: true}  # 0.75 Hz (paper) .. 5 Hz (fast-disturbance)
  disturbance_phase: {uniform: [0.0, 6.283185307179586], per_joint: true}
  disturbance_enabled: {value: [true, true, true, false]}          # joints 1-3, as in the paper
  # the twin's assumptions (docs/design.md): the speed reading's filter and delay, and the reflected
  # rotor inertia, the elbow's from Quanser's DYN (0.14 kg m^2, x1) to the datasheet arithmetic (0.28, x2)
  speed_filter_hz: {uniform: [10.0, 40.0]}
  speed_delay_steps: {integers: [0, 2]}
  armature_scale: {uniform: [[0.8, 0.8, 1.0, 0.8], [1.25, 1.25, 2.0, 1.25]], per_joint: true}
