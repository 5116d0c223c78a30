"""betty_kinematics."""
