"""The operator service: the one writer of the effective gait parameters."""
