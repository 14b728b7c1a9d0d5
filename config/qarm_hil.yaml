# qarm_hil parameters: ros2 run qarm_ehgo qarm_hil --ros-args --params-file config/qarm_hil.yaml
# The real QArm over Quanser's HIL board; -p board:=twin runs the twin board instead (no SDK).
# "/**/" matches the node in any namespace. Bring-up step by step: docs/real_arm.md.
/**/qarm_hil:
  ros__parameters:
    board: qarm_usb               # qarm_usb (Quanser's SDK) | twin (the twin board)
    board_identifier: "0"         # "0": the USB arm; "0@tcpip://localhost:18900?nagle='off'": QLabs' virtual QArm
    control_rate_hz: 500.0        # QArm control rate (application guide, table 1)
    clock_mode: wall              # a real arm runs on the wall clock only
    command_timeout_s: 0.1        # watchdog: the fault_action after 0.1 s without a valid command
    fault_action: hold            # a fault or the end: hold (position mode at the present angles) | limp (zero PWM)
    xi: [0.085, 0.065, 0.075, 0.1]  # paper, III-A: duty v_k = xi_k u_k
    joint_modes: [pwm, pwm, pwm, pwm]
    max_duty: 0.3                 # |duty| bound on every joint; raise it once the arm is known
    speed_limit: 2.0              # rad/s: faster stops the arm (latched until the rearm service)
    limit_margin_rad: 0.05        # soft limit = Quanser's joint range less this
    limit_zone_rad: 0.15          # duty towards the soft limit is zeroed within this of it
    allow_network_discovery: false  # true: start even when DDS reaches the lab's network
    disturbance_amplitude: [0.0, 0.0, 0.0, 0.0]
    disturbance_frequency: [0.75, 0.75, 0.75, 0.75]
    disturbance_phase: [0.0, 0.0, 0.0, 0.0]
    disturbance_enabled: [false, false, false, false]
    max_sim_time: 0.0             # s of board time, then torque off; 0 runs until stopped
    diagnostics_rate_hz: 50.0
    markers_rate_hz: 30.0
    publish_clock: true           # the board's time on /clock
    record: true                  # every run is recorded
    record_dir: ""
    scenario: manual
