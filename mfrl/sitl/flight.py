"""What ``mfrl sitl``'s vehicle does in flight (a part of :class:`~mfrl.sitl.vehicle.SitlVehicle`).

Each control period (:meth:`Flight.tick`): the mode sets the flight controller (take-off to the
target altitude, LAND at 0.5 m/s over the spot, RTL, hold a position with a hover wander, a
velocity target that times out), the physics steps, the landing detector and the failsafes run.
Armed on the ground without taking off for 10 s: disarms. LAND disarms on the ground. Contact
with anything but a gentle landing is a crash: disarmed, reported in a STATUSTEXT, no arming
again. The GCS failsafe (``FS_GCS_ENABLE`` / ``NAV_DLL_ACT``, off by default as on the
autopilots) and, for offboard control, the loss of the setpoint stream (``COM_OF_LOSS_T``) change
the mode as the profile says.
"""

from __future__ import annotations

import math

from mfrl.sitl.outbox import EARTH_RADIUS
from mfrl.sitl.profiles import HOME_AMSL, HOME_LAT, HOME_LON

__all__ = ["DISARM_DELAY", "LAND_SPEED", "WANDER_TAU", "Flight"]

#: Correlation time of the hover wander, s.
WANDER_TAU = 1.5
#: ArduPilot repeats a failing pre-arm check this often (s) while disarmed.
PREARM_EVERY = 30.0
DISARM_DELAY = 10.0  # s armed on the ground without a take-off
LAND_SPEED = 0.5  # m/s


class Flight:
    """The vehicle's flight: physics, modes, arming, take-off, landing, failsafes."""

    # --- physics -----------------------------------------------------------------------------
    @property
    def altitude(self) -> float:
        return float(self.quad.position[2]) - self.z_rest

    def ned(self) -> tuple[float, float, float]:
        """The local position it reports: its estimate, whose height may be off (the bias)."""
        x, y, z = self.quad.position.tolist()
        n, e, d = self.anchor.to_ned(x, y, z - self.z_rest)
        return n, e, d + self.height_bias()

    def height_bias(self) -> float:
        """Reported down less true down, m (PX4 SIH: its origin lies below the ground, and its
        height estimate rises slowly)."""
        drift = self.profile.origin_below_ground + self.height_drift * self.time
        return -(drift + self._takeoff_bias)

    def tick(self) -> None:
        """One control period."""
        quad, ctrl = self.quad, self.ctrl
        if self.wind is not None:
            quad.wind = self.wind.step()
        resting = not self.armed and self.landed
        if resting:
            self.time += self.dt  # at rest on the ground: no need to integrate
        else:
            self._guide()
            motors = (0.0,) * 4
            if self.armed and not self.landed_idle:
                self._wander_step()
                held = ctrl.position_setpoint
                if ctrl.mode == "position" and self._wanders():
                    ctrl._pos_sp = tuple(v + o for v, o in zip(held, self._offset, strict=True))
                motors = ctrl.update(quad)
                ctrl._pos_sp = held
            quad.step(motors, ctrl.substeps)
            self.time = self.time + self.dt
            if quad.crashed() and not self.crashed:
                self._crash()
        self._landing_detector()
        self._failsafes()
        self._prearm_text()
        if self.armed:
            self.battery = max(0.0, self.battery - self.dt * 0.02)

    def _wanders(self) -> bool:
        """Holding a position in the air (not taking off, not landing: a wander while touching
        down tips the vehicle over)."""
        return not (self.landed or self.taking_off or self.mode == "land")

    @property
    def landed_idle(self) -> bool:
        """Armed on the ground, not taking off: motors at idle (no thrust)."""
        return self.landed and not self.taking_off

    def _guide(self) -> None:
        """Set the controller from the mode (runs every control period)."""
        if not self.armed or self.landed_idle:
            return
        ctrl = self.ctrl
        x, y, z = self.quad.position.tolist()
        if self.taking_off:
            hx, hy, _ = self._hold
            ctrl.set_position(hx, hy, self.z_rest + self._target_alt)
            if self.altitude >= self._target_alt - 0.1:
                self.taking_off = False
                self._hold = (hx, hy, self.z_rest + self._target_alt)
                self.event("takeoff_complete", altitude=round(self.altitude, 3))
                if self.profile.after_takeoff_mode:
                    self._set_mode(self.profile.after_takeoff_mode)
            return
        if self.mode == "land":  # descend at LAND_SPEED (position gain 2 /s) over the spot
            hx, hy, _ = self._hold
            ctrl.set_position(hx, hy, max(z - LAND_SPEED / 2.0, self.z_rest - 0.05))
            return
        if self.mode == "rtl":
            hx, hy = self.anchor.start
            if math.hypot(x - hx, y - hy) < 0.2:
                self._set_mode("land")
            else:
                ctrl.set_position(hx, hy, max(z, self.z_rest + 1.0))
            return
        if self.mode == "guided" and ctrl.mode == "velocity" and self.time > self._vel_until:
            self._hold = (x, y, z)  # ArduPilot: the velocity target timed out
            ctrl.set_position(x, y, z)
        if self.mode != "guided":
            hx, hy, hz = self._hold
            ctrl.set_position(hx, hy, hz)

    def _landing_detector(self) -> None:
        if self.crashed:
            self.landed = True
            return
        low = self.altitude < 0.03 and float(self.quad.velocity @ self.quad.velocity) < 0.01
        if self.taking_off:
            self.landed = self.landed and self.altitude < 0.05
            return
        if low:
            self._low_since = self.time if self._low_since is None else self._low_since
            if not self.landed and self.time - self._low_since >= 0.5:
                self.landed = True
                self._idle_since = self.time
                self.event("landed")
                if self.armed and self.mode in ("land", "rtl"):
                    self._disarm("landed")
        else:
            self._low_since = None
            if self.altitude > 0.1:
                self.landed = False
        if self.armed and self.landed_idle and self.time - self._idle_since > DISARM_DELAY:
            self._disarm(self.profile.idle_disarm_text)

    def _crash(self) -> None:
        self.crashed = True
        other = self.quad.crash_geom
        name = self.quad.model.geom(other).name if other >= 0 else "?"
        self.statustext(2, f"Crash: Disarming (hit {name})")
        self.event("crash", geom=name)
        self._disarm("crash")

    def _failsafes(self) -> None:
        p = self.profile
        if p.offboard and self.mode == "guided" and self.armed:
            recent = [t for t in self._sp_times if self.time - t <= self.params["COM_OF_LOSS_T"]]
            if not recent:
                act, shown = p.offboard_loss_action(self.params)
                self.statustext(4, f"Failsafe activated: offboard lost, {act.upper()}")
                self.event("offboard_lost", action=act, shown=shown)
                self._set_mode(act, user=False, shown=shown)
        enable, limit, action = p.gcs_failsafe(self.params)
        if not enable or self._gcs_last is None or not self.armed or self.landed:
            return
        lost = self.time - self._gcs_last > limit
        if lost and not self._gcs_failsafe:
            self._gcs_failsafe = True
            self.statustext(2, f"GCS Failsafe: {action.upper()}")
            self.event("gcs_failsafe", action=action)
            self._set_mode(action, user=False)
        elif not lost:
            self._gcs_failsafe = False

    # --- state changes -----------------------------------------------------------------------
    def _set_mode(self, name: str, *, user: bool = True, shown: str | None = None) -> None:
        """Change the mode: the pilot's (``user``, as a command does) or a failsafe's, which
        the heartbeat may show as ``shown`` (PX4: the fallback mode that needs the RC it has
        not got, while it lands)."""
        self._shown_mode = None if user else shown
        if user and self.profile.mode_after_disarm(name):
            self._user_mode = name
        if name == self.mode:
            return
        x, y, z = self.quad.position.tolist()
        self._hold = (x, y, z)
        if name in ("guided", "hold", "brake", "stabilize", "posctl") and not self.landed:
            self.ctrl.set_position(x, y, z)
        self.mode = name
        self.event("mode", mode=name)
        self.statustext(6, f"Mode {name.upper()}")

    def _arm(self) -> None:
        self.armed = True
        self.home_down = self.ned()[2]  # PX4 and ArduPilot set home where they arm
        self._idle_since = self.time
        x, y, z = self.quad.position.tolist()
        self._hold = (x, y, z)
        self.ctrl.reset(self.quad)
        self.event("armed")
        self.statustext(6, "Arming motors")

    def _disarm(self, why: str) -> None:
        if not self.armed:
            return
        self.armed = False
        self.taking_off = False
        self._stuck_takeoff = False
        self._takeoff_bias = 0.0  # on the ground the estimate settles again
        self.event("disarmed", why=why)
        self.statustext(6, f"Disarming motors ({why})")
        back = self.profile.returns_to_user_mode and self._user_mode != self.mode
        self._shown_mode = None
        if back:  # PX4: the failsafe ends, the pilot's last arming mode returns (OFFBOARD)
            self.mode = self._user_mode
            self.event("mode", mode=self.mode, why="disarmed")

    def _ekf_ready(self) -> bool:
        return self.profile.ready(self.time, self.boot_time)

    def _positioned(self) -> bool:
        """A local position is reported (ArduPilot once its EKF has an origin, PX4 early)."""
        return self.profile.positioned(self.time, self.boot_time)

    def _armable(self) -> bool:
        """PX4 arms before its estimator is ready (a take-off then does not climb)."""
        return self.profile.armable(self.time, self.boot_time)

    def _prearm_text(self) -> None:
        """Say the failing pre-arm check now and then while not ready (ArduPilot)."""
        text = self.profile.prearm_text
        due = self.time - self._prearm_said >= PREARM_EVERY and self.time >= 1.0
        if text and not self.armed and not self._ekf_ready() and due:
            self._prearm_said = self.time
            self.statustext(4, text)

    def _wander_step(self) -> None:
        """Advance the hover wander (an Ornstein-Uhlenbeck offset of the held position)."""
        if not self.wander:
            return
        a = math.exp(-self.dt / WANDER_TAU)
        sigma = 0.5 * self.wander * math.sqrt(1.0 - a * a)
        for i in range(3):
            scale = 0.3 if i == 2 else 1.0  # less in height
            self._offset[i] = a * self._offset[i] + scale * sigma * self._rng.gauss(0.0, 1.0)

    def _try_arm(self) -> bool:
        if self.armed:
            return True
        armable = ("guided", "hold", "stabilize", "brake", "posctl")
        why = None
        if self.crashed:
            why = "PreArm: vehicle crashed; restart mfrl sitl"
        elif not self._armable():
            why = "PreArm: EKF not ready (waiting for position)"
        elif self.mode not in armable:
            why = f"Arm: Mode {self.mode.upper()} not armable"
        elif self.profile.offboard and self.mode == "guided" and not self._offboard_ready():
            why = "Arming denied: no offboard signal"
        elif not self.landed:
            why = "Arm: vehicle is not on the ground"
        if why:
            self.statustext(3, why)
            return False
        self._arm()
        return True

    def _takeoff(self, alt_param: float, lat: float = math.nan, lon: float = math.nan) -> bool:
        if not self.armed or not self.landed or self.taking_off:
            self.statustext(3, "Takeoff: not armed on the ground")
            return False
        need = self.profile.takeoff_needs_mode
        if need and self.mode != need:
            self.statustext(3, f"Takeoff: mode is not {need.upper()}")
            return False
        amsl = HOME_AMSL - self.ned()[2]  # where it thinks it stands, above mean sea level
        alt = self.profile.takeoff_altitude(alt_param, self.params, amsl)
        if not (math.isfinite(alt) and alt > 0.2):
            self.statustext(3, f"Takeoff: bad altitude {alt:.1f} m")
            return False
        far = math.isfinite(lat) and math.isfinite(lon) and self._distance_to(lat, lon) > 100 * alt
        if self.profile.stuck_takeoff(far, self._ekf_ready()):
            self._stuck_takeoff = True
            self.event("takeoff_stuck", altitude=alt, far=far)
            return True
        # the estimate rises as it spins up: the take-off ends that much lower (not below the
        # ground, where it would never lift off)
        self._takeoff_bias = min(self.takeoff_rise, alt - 0.2)
        self._target_alt = float(alt) - self._takeoff_bias
        self.taking_off = True
        x, y, _ = self.quad.position.tolist()
        self._hold = (x, y, self.z_rest + self._target_alt)
        self.ctrl.reset(self.quad)
        if self.profile.takeoff_mode:
            self._set_mode(self.profile.takeoff_mode)
        self.event("takeoff", altitude=alt)
        return True

    def _distance_to(self, lat: float, lon: float) -> float:
        """Horizontal distance from home to a latitude and longitude (deg), m."""
        dn = math.radians(lat - HOME_LAT) * EARTH_RADIUS
        de = math.radians(lon - HOME_LON) * EARTH_RADIUS * math.cos(math.radians(HOME_LAT))
        return math.hypot(dn, de)
