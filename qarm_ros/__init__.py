"""Shared ROS 2 plumbing of the package, the bottom layer: start-up, executors, QoS, stamps,
parameters, the wire interface table, the raw topic mirror, provenance and config files.

Nothing here imports the package's other layers; the modules that the ROS-free cores use
(`interface`, `files`, `provenance`, `realtime`, `errors`) import no rclpy either.
"""
