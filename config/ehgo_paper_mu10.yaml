# The paper's gains with mu_k ten times the model-derived value (joints 1-3).
# The paper does not give mu. With the model's mu its small alphas leave the twin at about
# 0.12 rad of joint error; a mu ten times larger multiplies the feedback part of eq. 11 by
# mu_used / mu_true = 10 (the EHGO absorbs the rest into sigma_hat) and brings the twin to
# the paper's reported ~0.01 rad. See README, "The paper's gains".
/**/ehgo_controller:
  ros__parameters:
    mode: ehgo
    observer_hold: foh
    base_joint.alpha1: 1.0
    base_joint.alpha2: 2.0
    base_joint.epsilon: 0.075
    base_joint.gamma1: 40.0
    base_joint.gamma2: 20.0
    base_joint.gamma3: 30.0
    base_joint.mu: 3.822
    base_joint.saturation: 15.0
    shoulder_joint.alpha1: 1.5
    shoulder_joint.alpha2: 3.0
    shoulder_joint.epsilon: 0.075
    shoulder_joint.gamma1: 15.0
    shoulder_joint.gamma2: 3.0
    shoulder_joint.gamma3: 15.0
    shoulder_joint.mu: 4.858
    shoulder_joint.saturation: 15.0
    arm_joint.alpha1: 2.75
    arm_joint.alpha2: 1.75
    arm_joint.epsilon: 0.1
    arm_joint.gamma1: 50.0
    arm_joint.gamma2: 10.0
    arm_joint.gamma3: 50.0
    arm_joint.mu: 2.167
    arm_joint.saturation: 7.0
    wrist_joint.alpha1: 30.0
    wrist_joint.alpha2: 30.0
    wrist_joint.epsilon: 0.0066666667
    wrist_joint.gamma1: 3.0
    wrist_joint.gamma2: 3.0
    wrist_joint.gamma3: 1.0
    wrist_joint.mu: 0.0504
    wrist_joint.saturation: 4.0
