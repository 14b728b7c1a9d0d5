"""Shared ROS 2 plumbing of the package, the bottom layer: start-up, executors, QoS, stamps,
parameters, the wire interface table, the raw topic mirror, provenance and config files.

Nothing here imports `qarm_sim` or `ehgo_control`; the modules that the ROS-free cores use
(`interface`, `files`, `provenance`) import no rclpy either.
"""
