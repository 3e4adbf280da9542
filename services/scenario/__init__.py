"""Scenario service: timed gait requests to the operator (the ``vaeloco up`` demo)."""
