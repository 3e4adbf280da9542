"""The planner service: plan sources that turn RobotState (and GaitParams) into a Plan at 400 Hz.

``stand``   a model-free standing plan (hold, sway, lift one leg) for bring-up and WBC tests.
``expert``  the model-based trot planner that makes the VAE's dataset (paper §IV-A).
``vae``     the VAE planner (drive signal, latent filter, decode; paper §III), the default.

The WBC does not need to know which source planned: every Plan carries the same rows.
"""
