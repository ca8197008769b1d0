"""``mfrl sitl``: a MAVLink multicopter backed by the MuJoCo rung's physics and flight controller.

The vehicle is the MuJoCo quadrotor (:class:`~mfrl.vehicle.Quadrotor`) in the scene (obstacles of
levels ``<= level``), flown by our :class:`~mfrl.vehicle.FlightController`, optionally in the
MuJoCo-wind rung's wind field. It boots on the ground at the scene's start cell centre, which is
its local NED origin (``heading_deg``: compass bearing of the scene's +y axis). It speaks the
subset of MAVLink 2 the mavlink rung uses, the way ArduPilot Copter 4.7 does in GUIDED mode
(``autopilot="ardupilot"``) or PX4 in OFFBOARD (``autopilot="px4"``), each autopilot's
differences in one profile (:mod:`~mfrl.sitl.profiles`):

* :mod:`~mfrl.sitl.vehicle`: the options, the vehicle's state, the serving loop in simulated
  time, the event log;
* :mod:`~mfrl.sitl.flight`: physics, modes, arming, take-off, landing, failsafes;
* :mod:`~mfrl.sitl.inbox`: commands, setpoints, parameters it receives;
* :mod:`~mfrl.sitl.outbox`: the telemetry it sends;
* :mod:`~mfrl.sitl.lossy`: loss and latency on its link.

``loss`` and ``latency`` degrade the link both ways; :meth:`SitlVehicle.toggle_cut` (``SIGUSR1``
for ``mfrl sitl``) cuts it or restores it. An event log (JSON lines: wall time, simulated time,
what happened) records what the vehicle received and did, and at the end the link's packet
counts (``link``: sent, dropped out, received, dropped in).
"""

from mfrl.sitl.profiles import HOME_AMSL, HOME_LAT, HOME_LON, PROFILES, SitlProfile
from mfrl.sitl.vehicle import SitlOptions, SitlVehicle

__all__ = [
    "HOME_AMSL",
    "HOME_LAT",
    "HOME_LON",
    "PROFILES",
    "SitlOptions",
    "SitlProfile",
    "SitlVehicle",
]
