"""The simulator: Pinocchio's ABA with forces on any link, the measurement and actuator models, the log."""
