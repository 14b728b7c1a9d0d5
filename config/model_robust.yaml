# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-18T08:34:42+00:00.
# model: study model_robust, 100 trials, trial 41: worst tool error 4.96 mm, worst TV(u) 1618/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   model params: base_joint.bandwidth 31, shoulder_joint.bandwidth 64.96, arm_joint.bandwidth 55.41, sigma_ratio 1.034, alpha1 22.46, alpha2 17.14
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 22.4601898361
    base_joint.alpha2: 17.1398865342
    base_joint.epsilon: 0.0322572071
    base_joint.gamma1: 3.0344608159
    base_joint.gamma2: 3.0689216318
    base_joint.gamma3: 1.0344608159
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 22.4601898361
    shoulder_joint.alpha2: 17.1398865342
    shoulder_joint.epsilon: 0.0153933618
    shoulder_joint.gamma1: 3.0344608159
    shoulder_joint.gamma2: 3.0689216318
    shoulder_joint.gamma3: 1.0344608159
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 22.4601898361
    arm_joint.alpha2: 17.1398865342
    arm_joint.epsilon: 0.0180478071
    arm_joint.gamma1: 3.0344608159
    arm_joint.gamma2: 3.0689216318
    arm_joint.gamma3: 1.0344608159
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
    base_joint.pid_kp: 1500.0
    base_joint.pid_ki: 9000.0
    base_joint.pid_kd: 70.0
    base_joint.pid_filter_rad_s: 150.0
    shoulder_joint.pid_kp: 1500.0
    shoulder_joint.pid_ki: 9000.0
    shoulder_joint.pid_kd: 70.0
    shoulder_joint.pid_filter_rad_s: 150.0
    arm_joint.pid_kp: 1500.0
    arm_joint.pid_ki: 9000.0
    arm_joint.pid_kd: 70.0
    arm_joint.pid_filter_rad_s: 150.0
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
