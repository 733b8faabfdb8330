"""Robot models: URDF or example-robot-data arms in Pinocchio, and our own URDF checks."""
