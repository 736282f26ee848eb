"""Independent checks: Pinocchio models, the numpy reference controller, the closed loop."""
