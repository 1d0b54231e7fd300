"""Synthetic telemetry streams and the dashboard demo that logs them with no vehicle."""
