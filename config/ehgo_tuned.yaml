# Gains tuned for the twin (ros2 run qarm_ehgo ehgo_controller --ros-args --params-file config/ehgo_tuned.yaml).
#
# Method:
# - Observer: gamma = (3, 3, 1) puts all three roots of s^3 + g1 s^2 + g2 s + g3 at -1,
#   so the EHGO poles are a real triple pole at -1/epsilon: no lightly damped pair.
#   epsilon = 1/150 s (150 rad/s, 24 Hz): h/epsilon = 0.3 at 500 Hz, so the exact
#   discretisation is comfortably resolved, and quantisation noise (12-bit encoders)
#   amplified into sigma_hat stays well inside the duty range. Swept 50..200 rad/s in
#   batch mode (ehgo_control/experiment/batch.py); 150 gave the lowest error.
# - Backstepping: alpha1 = alpha2 = 30 gives error dynamics s^2 + 60 s + 901 (poles
#   -30 +- 1j), five times slower than the observer, as the separation argument of
#   Theorem 1 wants.
# - mu_k: inverse of the input gain d(qdd_k)/d(u_k) = (M^-1)_kk n_k tau_stall,k xi_k of
#   the twin at rest at the circle's centre pose (0.4, 0.2, 0.2) m (see
#   QArmTwin.input_gain; test_gains.py checks these numbers against it).
# - S_k: the paper's (15, 15, 7); the wrist 4.
/**/ehgo_controller:
  ros__parameters:
    mode: ehgo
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
