"""The sim service: MuJoCo ANYmal behind the robot interface (the hardware-abstraction boundary)."""
