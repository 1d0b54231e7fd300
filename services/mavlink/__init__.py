"""A MAVLink bridge: ground stations (QGroundControl, Mission Planner, MAVProxy) see the blimp.

Pure modules (identity and mode numbers, the parameter short-name table, MANUAL_CONTROL to
sticks, message builders that take time explicitly) and one `service.py` shell.
"""
