"""MuJoCo digital twin of the Quanser QArm and its hardware interface."""
