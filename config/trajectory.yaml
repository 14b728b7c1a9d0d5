# trajectory parameters: the paper's tool-point circle (section III-A).
/**/trajectory:
  ros__parameters:
    path: circle
    circle_center_x: 0.4
    circle_center_y: 0.2
    circle_radius: 0.1
    circle_frequency: 0.125
    circle_height: 0.20     # not in the paper; keeps every joint well inside its range
    wrist_angle: 0.0
    start_v_max: 1.0
    start_a_max: 1.5
    start_duration: 0.0     # 0: shortest blend within the bounds
    control_rate_hz: 500.0
    horizon: 10             # points per window: 20 ms ahead
    publish_every: 5        # a window every 5 states (10 ms), overlapping the last
