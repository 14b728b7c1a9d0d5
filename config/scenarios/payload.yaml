# Beyond the paper: 0.35 kg in the gripper (the QArm's continuous rated payload), no retuning.
description: "0.35 kg payload at the tool point, unknown to the controller"
duration_s: 16.0
transient_s: 2.0
sim:
  payload_mass: 0.35
trajectory: {}
claims: {}
