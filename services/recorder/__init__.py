"""The recorder service: every message under ``vaeloco/<robot>/**`` into one MCAP file per run."""
