"""Moved to :mod:`vaeloco.gait_metrics` (beside the closed loop); these names stay here only until
``vaeloco/report.py`` imports them from there."""

from vaeloco.gait_metrics import full_stance_runs, swing_runs, twist_tracking_errors

__all__ = ["full_stance_runs", "swing_runs", "twist_tracking_errors"]
