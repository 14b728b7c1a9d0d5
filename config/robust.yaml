# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-24T19:04:36+00:00.
# tone: study tone_gated, 140 trials, trial 138: worst tool error 2.04 mm, worst TV(u) 1180/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3, twin-7-0, twin-7-1, twin-7-2, twin-7-3, twin-7-4, twin-7-5
#   tone params: base_joint.sigma_rate 2.892, shoulder_joint.sigma_rate 11.96, arm_joint.sigma_rate 31.33, angle_std 0.003326, speed_std 0.2416, alpha1 6.605, alpha2 31.64, tone_rate 23.07, tone_gate 40.53
# pid: study pid_mixed, 140 trials, trial 130: worst tool error 5.38 mm, worst TV(u) 1976/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3, twin-7-0, twin-7-1, twin-7-2, twin-7-3, twin-7-4, twin-7-5
#   pid params: base_joint.bandwidth 15.68, shoulder_joint.bandwidth 14.35, arm_joint.bandwidth 21.88, integral_ratio 0.4208, filter_rad_s 40.2
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 6.6051187559
    base_joint.alpha2: 31.6410425128
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 6.6051187559
    shoulder_joint.alpha2: 31.6410425128
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 6.6051187559
    arm_joint.alpha2: 31.6410425128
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
    base_joint.pid_kp: 452.8730092058
    base_joint.pid_ki: 1622.7306568422
    base_joint.pid_kd: 37.9620492409
    base_joint.pid_filter_rad_s: 40.2032791707
    shoulder_joint.pid_kp: 379.1778337386
    shoulder_joint.pid_ki: 1243.2148691343
    shoulder_joint.pid_kd: 34.7362474388
    shoulder_joint.pid_filter_rad_s: 40.2032791707
    arm_joint.pid_kp: 881.4300007066
    arm_joint.pid_ki: 4406.1931043363
    arm_joint.pid_kd: 52.9608983637
    arm_joint.pid_filter_rad_s: 40.2032791707
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
    mode: kalman
    pid_use_speed: true
    pid_nominal: true
    kalman_nominal: true
    nominal_model: nominal_friction.yaml
    kalman_tone_rate:
    - 23.065941832358536
    - 23.065941832358536
    - 23.065941832358536
    - 0.0
    kalman_tone_gate: 40.5322527292
    kalman_sigma_rate:
    - 2.8916938762733766
    - 11.964738617509331
    - 31.328232462107774
    - 50.0
    kalman_angle_std: 0.003326411
    kalman_speed_std: 0.2415645502
