"""The control core, free of ROS: the paper's observer (eqs. 16-18), law (eq. 11) and saturation
(eq. 19), the baselines, references, the reference gate, the registry of controllers and batch
mode. The nodes (ehgo_control.nodes) wire these to topics."""
