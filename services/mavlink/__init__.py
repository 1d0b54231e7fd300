"""A MAVLink bridge: ground stations (QGroundControl, Mission Planner, MAVProxy) see the blimp.

Pure modules (identity and mode numbers, the parameter short-name table, MANUAL_CONTROL and
RC_CHANNELS_OVERRIDE to sticks, stream rates, the bridge's own parameters, the udpin sender
check, message builders that take time explicitly) and one `service.py` shell.
"""
