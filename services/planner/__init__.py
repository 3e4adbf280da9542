"""The planner service: plan sources that turn RobotState (and GaitParams) into a Plan at 400 Hz.

``stand``  a model-free standing plan (hold, sway, lift one leg) for bring-up and WBC tests.
Later: the model-based expert trot planner that makes the dataset (paper §IV-A, DESIGN §7) and the
VAE planner (drive signal, latent filter, decode; paper §III, DESIGN §6). The WBC does not need
to know which source planned (DESIGN §3).
"""
