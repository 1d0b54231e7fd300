"""Measurement scripts (`python -m lab.measure.NAME`): viewer lag, hand-off latency, payload RSS,
the flight laws' swing figures. They print figures; they are not tests."""
