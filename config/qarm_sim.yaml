# qarm_sim parameters: ros2 run qarm_ehgo qarm_sim --ros-args --params-file config/qarm_sim.yaml
# "/**/" matches the node in any namespace (-r __ns:=/other runs a second arm).
/**/qarm_sim:
  ros__parameters:
    control_rate_hz: 500.0        # QArm control rate (application guide, table 1)
    physics_rate_hz: 2000.0       # MuJoCo substeps: 4 per control period
    clock_mode: wall              # wall (500 Hz like the hardware) | lockstep (run_experiment's default)
    real_time_factor: 1.0         # wall mode only
    lockstep_timeout_s: 10.0
    command_timeout_s: 0.1        # watchdog: torque off after 0.1 s of sim time without a command
    fault_action: hold            # the watchdog's and estop's answer: hold (position mode here) | limp (zero duty)
    xi: [0.085, 0.065, 0.075, 0.1]  # paper, III-A (wrist not given: 0.1)
    coulomb_scale: [1.0, 1.0, 1.0, 1.0]  # x the model's Coulomb friction per joint
    viscous_scale: [1.0, 1.0, 1.0, 1.0]  # x the model's viscous friction per joint
    armature_scale: [1.0, 1.0, 1.0, 1.0]  # x the reflected rotor inertia per joint (Quanser's DYN)
    joint_modes: [pwm, pwm, pwm, pwm]
    initial_pose: [0.0, 0.0, 0.0, 0.0]
    reset_pose: [0.0, 0.0, 0.0, 0.0]
    disturbance_amplitude: [0.0, 0.0, 0.0, 0.0]
    disturbance_frequency: [0.75, 0.75, 0.75, 0.75]
    disturbance_phase: [0.0, 0.0, 0.0, 0.0]
    disturbance_enabled: [false, false, false, false]
    record: true
    scenario: manual
