# Base of the Kalman filter's tuning with the identified friction (./scripts/tune --controller kalman
# --study kalman_friction --base config/tuning/kalman_friction.yaml): the hand-tuned mu and S, and the
# nominal model of config/nominal_friction.yaml (gravity, input gain, viscous and Coulomb friction, fitted
# by scripts/identify --friction) in the filter's model and the law, its friction taken at the reference's
# speed (kalman_nominal). The PID of config/tuning/pid_friction.yaml knows the same.
/**/ehgo_controller:
  ros__parameters:
    mode: kalman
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
    kalman_nominal: true
    nominal_model: nominal_friction.yaml
