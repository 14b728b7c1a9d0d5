# The Kalman filter with an internal model of the disturbance (control.kalman, kalman_tone_rate > 0; its
# frequency estimated online, control.tone), beside twins_robust.yaml's PID. Picked by hand, not by the tuner,
# on the 24 training twins of config/tuning/train_twins.yaml (seed 7; none of scripts/robustness' twins):
# config/twins_robust.yaml's filter (study kalman_twins, trial 27) with a tone of rate 100 on joints 1-3 and
# its sigma rates scaled by 0.3 (the bias now carries only the slow part). Of the nine variants tried there
# (docs/robustness.md), it has the lowest worst tool error (1.85 mm worst of 24, against 2.93 for trial 27),
# at a median TV(u) of 722/s against 1467 (`./scripts/robustness --twins 24 --seed 7`). The wrist keeps its
# sigma rate (it does not move the tool point).
# The PID is config/twins_robust.yaml's (study pid_twins, trial 42), unchanged: a sinusoid of unknown
# frequency is not a thing it is given.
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
    - 4.8288779051
    - 31.1431391464
    - 15.1199077491
    - 50.0
    kalman_tone_rate:
    - 100.0
    - 100.0
    - 100.0
    - 0.0
    kalman_tone_band:
    - 0.25
    - 5.0
    kalman_angle_std: 0.0026623637
    kalman_speed_std: 0.0111155248
