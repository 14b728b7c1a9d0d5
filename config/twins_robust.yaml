# Gains tuned by ./scripts/tune (Optuna, experiment/tuning.py) for every training scenario at
# once: objectives, the worst case over the scenarios of the max tool error and of the total
# variation of u per second. Base: tuned; the wrist keeps the base's gains.
# Written 2026-12-24T10:30:28+00:00.
# kalman: study kalman_twins, 45 trials, trial 27: worst tool error 2.93 mm, worst TV(u) 3212/s over twin-7-0, twin-7-1, twin-7-2, twin-7-3, twin-7-4, twin-7-5, twin-7-6, twin-7-7, twin-7-8, twin-7-9, twin-7-10, twin-7-11, twin-7-12, twin-7-13, twin-7-14, twin-7-15, twin-7-16, twin-7-17, twin-7-18, twin-7-19, twin-7-20, twin-7-21, twin-7-22, twin-7-23
#   kalman params: base_joint.sigma_rate 16.1, shoulder_joint.sigma_rate 103.8, arm_joint.sigma_rate 50.4, angle_std 0.002662, speed_std 0.01112, alpha1 10.54, alpha2 44.43
# pid: study pid_twins, 56 trials, trial 42: worst tool error 3.26 mm, worst TV(u) 2313/s over twin-7-0, twin-7-1, twin-7-2, twin-7-3, twin-7-4, twin-7-5, twin-7-6, twin-7-7, twin-7-8, twin-7-9, twin-7-10, twin-7-11, twin-7-12, twin-7-13, twin-7-14, twin-7-15, twin-7-16, twin-7-17, twin-7-18, twin-7-19, twin-7-20, twin-7-21, twin-7-22, twin-7-23
#   pid params: base_joint.bandwidth 28.06, shoulder_joint.bandwidth 28.6, arm_joint.bandwidth 22.83, integral_ratio 0.06255, filter_rad_s 60.08
/**/ehgo_controller:
  ros__parameters:
    observer_hold: foh
    base_joint.alpha1: 10.5432032878
    base_joint.alpha2: 44.4325009019
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 10.5432032878
    shoulder_joint.alpha2: 44.4325009019
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 10.5432032878
    arm_joint.alpha2: 44.4325009019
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
    base_joint.pid_kp: 885.9636697026
    base_joint.pid_ki: 1382.2490504868
    base_joint.pid_kd: 57.8783602365
    base_joint.pid_filter_rad_s: 60.0781421104
    shoulder_joint.pid_kp: 920.2703045649
    shoulder_joint.pid_ki: 1463.3073122955
    shoulder_joint.pid_kd: 58.9883116472
    shoulder_joint.pid_filter_rad_s: 60.0781421104
    arm_joint.pid_kp: 586.1857610772
    arm_joint.pid_ki: 743.9013169792
    arm_joint.pid_kd: 47.0788552636
    arm_joint.pid_filter_rad_s: 60.0781421104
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
    - 16.096259683699945
    - 103.81046382134593
    - 50.39969249704931
    - 50.0
    kalman_angle_std: 0.0026623637
    kalman_speed_std: 0.0111155248
