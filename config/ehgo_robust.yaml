# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-16T04:16:22+00:00.
# ehgo: study ehgo_robust, 200 trials, trial 83: worst tool error 2.37 mm, worst TV(u) 2991/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   ehgo params: base_joint.bandwidth 59.82, shoulder_joint.bandwidth 60.22, arm_joint.bandwidth 100.3, sigma_ratio 1.324, alpha1 19.4, alpha2 30.31
# pid: study pid_robust, 200 trials, trial 143: worst tool error 4.40 mm, worst TV(u) 7500/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   pid params: base_joint.bandwidth 20.53, shoulder_joint.bandwidth 11.78, arm_joint.bandwidth 19.49, integral_ratio 0.9604, filter_rad_s 54.29
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 19.3995640985
    base_joint.alpha2: 30.3119125853
    base_joint.epsilon: 0.0167172257
    base_joint.gamma1: 3.3236445673
    base_joint.gamma2: 3.6472891347
    base_joint.gamma3: 1.3236445673
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 19.3995640985
    shoulder_joint.alpha2: 30.3119125853
    shoulder_joint.epsilon: 0.0166052714
    shoulder_joint.gamma1: 3.3236445673
    shoulder_joint.gamma2: 3.6472891347
    shoulder_joint.gamma3: 1.3236445673
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 19.3995640985
    arm_joint.alpha2: 30.3119125853
    arm_joint.epsilon: 0.0099713042
    arm_joint.gamma1: 3.3236445673
    arm_joint.gamma2: 3.6472891347
    arm_joint.gamma3: 1.3236445673
    arm_joint.mu: 0.2167
    arm_joint.saturation: 7.0
    wrist_joint.alpha1: 30.0
    wrist_joint.alpha2: 30.0
    wrist_joint.epsilon: 0.0066666667
    wrist_joint.gamma1: 3.0
    wrist_joint.gamma2: 3.0
    wrist_joint.gamma3: 1.0
    wrist_joint.mu: 0.0504
    wrist_joint.saturation: 4.0
    base_joint.pid_kp: 1230.9267182187
    base_joint.pid_ki: 8308.9790926481
    base_joint.pid_kd: 60.7736894091
    base_joint.pid_filter_rad_s: 54.292204546
    shoulder_joint.pid_kp: 405.1373417004
    shoulder_joint.pid_ki: 1568.9271544377
    shoulder_joint.pid_kd: 34.8658807031
    shoulder_joint.pid_filter_rad_s: 54.292204546
    arm_joint.pid_kp: 1109.379211829
    arm_joint.pid_ki: 7109.1782544688
    arm_joint.pid_kd: 57.6951775992
    arm_joint.pid_filter_rad_s: 54.292204546
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
