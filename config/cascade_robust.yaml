# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-18T08:39:50+00:00.
# cascade: study cascade_robust, 100 trials, trial 72: worst tool error 3.71 mm, worst TV(u) 1133/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   cascade params: base_joint.bandwidth 32.49, shoulder_joint.bandwidth 28.89, arm_joint.bandwidth 48.67, sigma_ratio 0.6675, alpha1 12.72, alpha2 27.16, cascade_ratio 1.503
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 12.7222962701
    base_joint.alpha2: 27.15658658
    base_joint.epsilon: 0.030781552
    base_joint.gamma1: 2.6674725408
    base_joint.gamma2: 2.3349450817
    base_joint.gamma3: 0.6674725408
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 12.7222962701
    shoulder_joint.alpha2: 27.15658658
    shoulder_joint.epsilon: 0.0346094332
    shoulder_joint.gamma1: 2.6674725408
    shoulder_joint.gamma2: 2.3349450817
    shoulder_joint.gamma3: 0.6674725408
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 12.7222962701
    arm_joint.alpha2: 27.15658658
    arm_joint.epsilon: 0.0205480567
    arm_joint.gamma1: 2.6674725408
    arm_joint.gamma2: 2.3349450817
    arm_joint.gamma3: 0.6674725408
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
    cascade_ratio: 1.5034639338
