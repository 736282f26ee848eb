"""Independent implementations the generated code is judged by: Pinocchio models of the robot and
a numpy reference of the controller (written from the paper, not from the C)."""
