"""The shipped VAE checkpoints (package data: ``vaeloco.models``)."""
