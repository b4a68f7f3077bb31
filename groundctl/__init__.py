"""groundctl: the ground station (links, mission client, commands, telemetry, controller, UI).

Every module speaks MAVLink 2 through the explicit v20 dialect (``pymavlink.dialects.v20``), never through
``mavutil``'s environment switch, so importing groundctl changes nothing in the process's environment.
"""
