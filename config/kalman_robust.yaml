# The Kalman filter and its equally informed PID tuned on config/tuning/train.yaml (no noise levels; studies
# kalman_robust and pid_speed, docs/tuning.md "Before"): config/robust.yaml from 2026-12-18 to 2026-12-21, kept
# for users who want accuracy without noise: 0.93 mm nominal, 2.07 with the disturbance, 100 % of 1000 uncertain
# twins within the paper's bounds (p95 3.40 mm), but behind its PID in 3 of 11 scenarios and on the nominal
# circle from 0.5 counts of encoder noise. --gains kalman_robust.yaml (its mode: kalman).
# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-18T08:19:14+00:00 (mode added by hand, as
# tune --compare now writes it: the variant this file selects).
# kalman: study kalman_robust, 100 trials, trial 61: worst tool error 2.55 mm, worst TV(u) 1991/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   kalman params: base_joint.sigma_rate 67.86, shoulder_joint.sigma_rate 10.26, arm_joint.sigma_rate 213.9, angle_std 0.007479, speed_std 0.01879, alpha1 29.64, alpha2 36.07
# pid: study pid_speed, 100 trials, trial 88: worst tool error 3.37 mm, worst TV(u) 2045/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay
#   pid params: base_joint.bandwidth 15.51, shoulder_joint.bandwidth 20.72, arm_joint.bandwidth 27.72, integral_ratio 0.5336, filter_rad_s 47.17
/**/ehgo_controller:
  ros__parameters:
    mode: kalman
    observer_hold: foh
    base_joint.alpha1: 29.6415088598
    base_joint.alpha2: 36.0732740875
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 29.6415088598
    shoulder_joint.alpha2: 36.0732740875
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 29.6415088598
    arm_joint.alpha2: 36.0732740875
    arm_joint.epsilon: 0.0066666667
    arm_joint.gamma1: 3.0
    arm_joint.gamma2: 3.0
    arm_joint.gamma3: 1.0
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
    base_joint.pid_kp: 497.3071660741
    base_joint.pid_ki: 1991.0359633581
    base_joint.pid_kd: 39.29697956
    base_joint.pid_filter_rad_s: 47.1651584543
    shoulder_joint.pid_kp: 887.6189849421
    shoulder_joint.pid_ki: 4747.6850643111
    shoulder_joint.pid_kd: 52.5000967316
    shoulder_joint.pid_filter_rad_s: 47.1651584543
    arm_joint.pid_kp: 1587.9100138209
    arm_joint.pid_ki: 11360.0661379175
    arm_joint.pid_kd: 70.2198271419
    arm_joint.pid_filter_rad_s: 47.1651584543
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
    pid_use_speed: true
    kalman_sigma_rate:
    - 67.85596239310215
    - 10.256952333994478
    - 213.93356187592417
    - 50.0
    kalman_angle_std: 0.0074788438
    kalman_speed_std: 0.0187904189
