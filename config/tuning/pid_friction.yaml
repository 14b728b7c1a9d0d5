# Base of the PID's tuning as informed as the Kalman filter of config/tuning/kalman_friction.yaml
# (./scripts/tune --controller pid --study pid_friction --base config/tuning/pid_friction.yaml): the
# derivative on the servos' speed reading (pid_use_speed) and config/nominal_friction.yaml's gravity and
# friction (at the reference's speed) as feed-forward, with its mu (pid_nominal).
/**/ehgo_controller:
  ros__parameters:
    mode: pid
    observer_hold: foh
    base_joint.alpha1: 30.0
    base_joint.alpha2: 30.0
    base_joint.epsilon: 0.0066666667
    base_joint.gamma1: 3.0
    base_joint.gamma2: 3.0
    base_joint.gamma3: 1.0
    base_joint.mu: 0.3822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 30.0
    shoulder_joint.alpha2: 30.0
    shoulder_joint.epsilon: 0.0066666667
    shoulder_joint.gamma1: 3.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 1.0
    shoulder_joint.mu: 0.4858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 30.0
    arm_joint.alpha2: 30.0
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
    pid_use_speed: true
    pid_nominal: true
    nominal_model: nominal_friction.yaml
