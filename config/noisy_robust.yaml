# config/robust.yaml from 2026-12-21 to 2026-12-24 (studies kalman_noisy and pid_speed_noisy, docs/tuning.md),
# kept for the numbers the docs quote for it; --gains noisy_robust.yaml (its mode: kalman).
# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-21T23:06:12+00:00.
# kalman: study kalman_noisy, 100 trials, trial 83: worst tool error 3.82 mm, worst TV(u) 1015/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3
#   kalman params: base_joint.sigma_rate 25.36, shoulder_joint.sigma_rate 12.58, arm_joint.sigma_rate 55.71, angle_std 0.008076, speed_std 0.04509, alpha1 17.44, alpha2 21.81
# pid: study pid_speed_noisy, 100 trials, trial 92: worst tool error 7.43 mm, worst TV(u) 1693/s over nominal, disturbance, encoder-noise, payload, mass-minus-30, mass-plus-30, fast-disturbance, command-delay, nominal-noise-0.5, nominal-noise-1, nominal-noise-3
#   pid params: base_joint.bandwidth 12.73, shoulder_joint.bandwidth 13.71, arm_joint.bandwidth 21.73, integral_ratio 0.3801, filter_rad_s 45.49
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 17.4396675433
    base_joint.alpha2: 21.8117627454
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 17.4396675433
    shoulder_joint.alpha2: 21.8117627454
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 17.4396675433
    arm_joint.alpha2: 21.8117627454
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
    base_joint.pid_kp: 285.1287491873
    base_joint.pid_ki: 783.6749788841
    base_joint.pid_kd: 30.292252383
    base_joint.pid_filter_rad_s: 45.4919925412
    shoulder_joint.pid_kp: 330.7437453205
    shoulder_joint.pid_ki: 979.0659062987
    shoulder_joint.pid_kd: 32.6254779095
    shoulder_joint.pid_filter_rad_s: 45.4919925412
    arm_joint.pid_kp: 831.4369420785
    arm_joint.pid_ki: 3902.280134193
    arm_joint.pid_kd: 51.7280039683
    arm_joint.pid_filter_rad_s: 45.4919925412
    wrist_joint.pid_kp: 1500.0
    wrist_joint.pid_ki: 9000.0
    wrist_joint.pid_kd: 70.0
    wrist_joint.pid_filter_rad_s: 150.0
    mode: kalman
    pid_use_speed: true
    kalman_sigma_rate:
    - 25.355290827446737
    - 12.576434152536327
    - 55.70983179231245
    - 50.0
    kalman_angle_std: 0.0080759857
    kalman_speed_std: 0.0450879839
