# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-22T02:37:59+00:00.
# kalman: study kalman_friction, 100 trials, trial 70: worst tool error 3.77 mm, worst TV(u) 1058/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3
#   kalman params: base_joint.sigma_rate 7.705, shoulder_joint.sigma_rate 10.84, arm_joint.sigma_rate 37.89, angle_std 0.005433, speed_std 0.006473, alpha1 15.73, alpha2 26.86
# pid: study pid_friction, 100 trials, trial 77: worst tool error 6.75 mm, worst TV(u) 1976/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3
#   pid params: base_joint.bandwidth 18.41, shoulder_joint.bandwidth 15.56, arm_joint.bandwidth 14.08, integral_ratio 0.4513, filter_rad_s 43.53
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 15.7296410487
    base_joint.alpha2: 26.8590142603
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 15.7296410487
    shoulder_joint.alpha2: 26.8590142603
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 15.7296410487
    arm_joint.alpha2: 26.8590142603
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
    base_joint.pid_kp: 645.0101095963
    base_joint.pid_ki: 2817.1227489043
    base_joint.pid_kd: 45.1339964183
    base_joint.pid_filter_rad_s: 43.52716128
    shoulder_joint.pid_kp: 460.7098134343
    shoulder_joint.pid_ki: 1700.5804532332
    shoulder_joint.pid_kd: 38.1447050275
    shoulder_joint.pid_filter_rad_s: 43.52716128
    arm_joint.pid_kp: 377.3742917225
    arm_joint.pid_ki: 1260.7078429466
    arm_joint.pid_kd: 34.5228534559
    arm_joint.pid_filter_rad_s: 43.52716128
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
    mode: kalman
    pid_use_speed: true
    pid_nominal: true
    kalman_nominal: true
    nominal_model: nominal_friction.yaml
    kalman_sigma_rate:
    - 7.704719159093302
    - 10.836062683204863
    - 37.88753945425774
    - 50.0
    kalman_angle_std: 0.0054331527
    kalman_speed_std: 0.0064734412
