"""Flying the real vehicle over MAVLink (the vehicle to rehearse against is :mod:`mfrl.sitl`).

Modules (only :mod:`~mfrl.mavlink.protocol` and those that use it import pymavlink):

* :mod:`~mfrl.mavlink.address`: connection strings (``udpin:``, ``udpout:``, ``tcp:``,
  ``tcpin:``, serial ``DEVICE,BAUD``);
* :mod:`~mfrl.mavlink.protocol`: pymavlink pinned to MAVLink 2 and the ``ardupilotmega``
  dialect, the tables taken from it, signing keys; :mod:`~mfrl.mavlink.links`: connections;
  :mod:`~mfrl.mavlink.params`: parameter encodings;
* :mod:`~mfrl.mavlink.autopilots`: ArduPilot and PX4, their modes and their differences;
* :mod:`~mfrl.mavlink.frames`: the scene frame anchored at the take-off point, and local NED;
* :mod:`~mfrl.mavlink.safety`: the geofence box, the speed limit, the moving setpoint;
* :mod:`~mfrl.mavlink.clock`: the vehicle's clock (SITL speed-ups);
* :mod:`~mfrl.mavlink.client`: the ground side, one job per part: the I/O thread and
  :mod:`~mfrl.mavlink.telemetry` cache, :mod:`~mfrl.mavlink.linkloss` (the link-loss
  failsafe), :mod:`~mfrl.mavlink.commands` (acknowledgements), :mod:`~mfrl.mavlink.parameters`,
  :mod:`~mfrl.mavlink.actions` (modes, arming, take-off, landing), :mod:`~mfrl.mavlink.offboard`
  (the setpoint stream);
* :mod:`~mfrl.mavlink.readiness` and :mod:`~mfrl.mavlink.prepare`: waiting for a booting
  autopilot, getting a link ready to fly on;
* :mod:`~mfrl.mavlink.settings`: the mavlink rung's configuration, resolved;
* :mod:`~mfrl.mavlink.preflight` and :mod:`~mfrl.mavlink.failsafes`: the checklist of
  ``mfrl fly`` and its recommended link-loss failsafes;
* :mod:`~mfrl.mavlink.relay`: a lossy UDP relay in front of a real autopilot's SITL.

The rung itself is :mod:`mfrl.rungs.mavlink`; docs/flying.md is the user's guide.
"""
