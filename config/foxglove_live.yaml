# foxglove_live parameters: ros2 run qarm_ehgo foxglove_live --ros-args --params-file config/foxglove_live.yaml
# Then in Foxglove: Open connection > Foxglove WebSocket > ws://localhost:8765, and
# Layouts > Import from file > config/foxglove/qarm.json.
/**/foxglove_live:
  ros__parameters:
    host: 127.0.0.1       # 0.0.0.0 to let another machine connect
    port: 8765
    exclude: [""]         # topics not served, e.g. [/rosout]
    latched_every_s: 2.0  # robot_description is sent again this often, for late clients
    nice: 10              # the viewer yields to the loop on a busy host (0: as the loop)
