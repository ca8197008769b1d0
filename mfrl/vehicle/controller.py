"""Cascaded multicopter flight controller in the style of PX4 / ArduPilot.

Loops, outer to inner, all run at ``control_dt`` (default 0.01 s, every fifth physics step):

    position P  ->  velocity PID  ->  acceleration setpoint
    -> thrust vector (tilt and thrust limits, vertical priority) + yaw -> attitude setpoint
    -> attitude P (quaternion error, shortest rotation)  ->  body-rate setpoint
    -> body-rate PID (+ gyroscopic feed-forward)  ->  torque setpoint
    -> X mixer with saturation handling (roll/pitch before yaw, collective shifted to fit)

Modes: position (``set_position``, horizontal speed limited to ``max_speed_xy``), velocity
(``set_velocity``), attitude (``set_attitude``) and body rates (``set_rates``); the last two are for
testing the inner loops. The arithmetic is plain Python on floats: for a four-motor vehicle this
is several times faster than numpy on tiny arrays.

Over 400 lines on purpose: the cascade's loops (position, velocity, attitude, rate, mixer) share
gains and limits and are tuned together.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from mfrl.vehicle.quadrotor import Quadrotor

__all__ = ["ControllerGains", "ControllerLimits", "FlightController"]

POSITION, VELOCITY, ATTITUDE, RATES = "position", "velocity", "attitude", "rates"


@dataclass(frozen=True)
class ControllerGains:
    """Loop gains. Accelerations are in m/s^2, angular accelerations in rad/s^2."""

    pos_xy: float = 2.0  # (m/s) per m
    pos_z: float = 2.0
    vel_xy_p: float = 6.0  # (m/s^2) per (m/s)
    vel_xy_i: float = 1.0  # (m/s^2) per (m/s s)
    vel_xy_d: float = 0.4  # (m/s^2) per (m/s^2)
    vel_z_p: float = 5.0
    vel_z_i: float = 2.0
    vel_z_d: float = 0.0
    att_rp: float = 8.0  # (rad/s) per rad
    att_yaw: float = 3.0
    rate_rp_p: float = 25.0  # (rad/s^2) per (rad/s)
    rate_rp_i: float = 10.0
    rate_rp_d: float = 0.0
    rate_yaw_p: float = 10.0
    rate_yaw_i: float = 2.0


@dataclass(frozen=True)
class ControllerLimits:
    """Saturation limits of the setpoints."""

    max_speed_xy: float = 2.0  # m/s
    max_speed_up: float = 1.5  # m/s
    max_speed_down: float = 1.0  # m/s
    max_tilt: float = math.radians(35.0)  # rad
    max_rate_rp: float = math.radians(220.0)  # rad/s
    max_rate_yaw: float = math.radians(120.0)  # rad/s
    max_thrust_fraction: float = 0.9  # of the four motors' total
    min_thrust_fraction: float = 0.05
    max_vel_integral: float = 3.0  # m/s^2 contributed by the velocity integrators
    max_rate_integral: float = 20.0  # rad/s^2 contributed by the rate integrators


class FlightController:
    """Cascaded position / velocity / attitude / rate controller for a :class:`Quadrotor`.

    Mass, inertia, motor layout and thrust limits are read from ``quad``. ``update(quad)`` returns
    the four motor thrust commands (N); :meth:`run` flies ``quad`` for a while, stepping the
    physics ``substeps`` times per control update.
    """

    def __init__(
        self,
        quad: Quadrotor,
        gains: ControllerGains | None = None,
        limits: ControllerLimits | None = None,
        control_dt: float = 0.01,
    ):
        self._gains = gains or ControllerGains()
        self._limits = limits or ControllerLimits()
        self.substeps = max(1, round(control_dt / quad.dt))
        #: Control period actually used: a whole number of physics steps.
        self.dt = self.substeps * quad.dt
        self.mass = quad.mass
        self.gravity = quad.gravity
        self.inertia = tuple(float(v) for v in quad.inertia)
        self.max_motor_thrust = quad.max_thrust
        xy, km = quad.motor_xy, quad.motor_yaw_moment
        alloc = np.vstack([np.ones(4), xy[:, 1], -xy[:, 0], km])
        mix = np.linalg.inv(alloc)
        if not np.allclose(mix[:, 0], 0.25):
            raise ValueError("the mixer assumes four motors sharing the collective equally")
        self._mix = tuple(tuple(float(v) for v in row[1:]) for row in mix)
        self._configure()
        self.reset(quad)

    @property
    def gains(self) -> ControllerGains:
        return self._gains

    @gains.setter
    def gains(self, value: ControllerGains) -> None:
        self._gains = value
        self._configure()

    @property
    def limits(self) -> ControllerLimits:
        return self._limits

    @limits.setter
    def limits(self, value: ControllerLimits) -> None:
        self._limits = value
        self._configure()

    def _configure(self) -> None:
        """Flatten gains and limits into tuples of floats for :meth:`update`."""
        g, lim = self._gains, self._limits
        total = 4.0 * self.max_motor_thrust
        self._kpos = (g.pos_xy, g.pos_z)
        self._kvel = (g.vel_xy_p, g.vel_xy_i, g.vel_xy_d, g.vel_z_p, g.vel_z_i, g.vel_z_d)
        self._katt = (g.att_rp, g.att_yaw)
        self._krate = (g.rate_rp_p, g.rate_rp_i, g.rate_rp_d, g.rate_yaw_p, g.rate_yaw_i)
        self._lvel = (lim.max_speed_xy, lim.max_speed_up, lim.max_speed_down)
        self._lthrust = (
            lim.max_thrust_fraction * total,
            lim.min_thrust_fraction * total,
            math.tan(lim.max_tilt),
            lim.max_vel_integral,
        )
        self._lrate = (lim.max_rate_rp, lim.max_rate_yaw, lim.max_rate_integral)

    # --- setpoints -----------------------------------------------------------------------------
    def reset(self, quad: Quadrotor | None = None) -> None:
        """Clear integrators; hold the vehicle's current position and yaw (if ``quad`` given)."""
        self._vi = [0.0, 0.0, 0.0]
        self._ri = [0.0, 0.0, 0.0]
        self._v_prev: tuple[float, float, float] | None = None
        self._w_prev: tuple[float, float] | None = None
        self.mode = POSITION
        self._pos_sp = (0.0, 0.0, 1.0)
        self._vel_sp = (0.0, 0.0, 0.0)
        self.yaw_setpoint = 0.0
        self._att_sp = (0.0, 0.0, 0.0)
        self._rate_sp = (0.0, 0.0, 0.0)
        self._thrust_sp = 0.0
        if quad is not None:
            x, y, z = quad.position.tolist()
            self.set_position(x, y, z, float(quad.euler[2]))
        #: Last intermediate setpoints (world-frame velocity and acceleration, body rates,
        #: body torque, collective thrust), for logging and tests.
        self.velocity_setpoint = (0.0, 0.0, 0.0)
        self.acceleration_setpoint = (0.0, 0.0, 0.0)
        self.rate_setpoint = (0.0, 0.0, 0.0)
        self.torque_setpoint = (0.0, 0.0, 0.0)
        self.thrust_setpoint = 0.0
        self.saturated = False

    def set_position(self, x: float, y: float, z: float, yaw: float | None = None) -> None:
        """Fly to ``(x, y, z)`` in the world frame and hold ``yaw`` (rad; None keeps the last)."""
        self.mode = POSITION
        self._pos_sp = (float(x), float(y), float(z))
        if yaw is not None:
            self.yaw_setpoint = yaw

    def set_velocity(self, vx: float, vy: float, vz: float, yaw: float | None = None) -> None:
        """Fly at the world-frame velocity ``(vx, vy, vz)`` and hold ``yaw``."""
        self.mode = VELOCITY
        self._vel_sp = (float(vx), float(vy), float(vz))
        if yaw is not None:
            self.yaw_setpoint = yaw

    def set_attitude(self, roll: float, pitch: float, yaw: float, thrust: float) -> None:
        """Hold attitude (ZYX Euler, rad) with collective ``thrust`` (N)."""
        self.mode = ATTITUDE
        self._att_sp = (float(roll), float(pitch), float(yaw))
        self._thrust_sp = float(thrust)

    def set_rates(self, p: float, q: float, r: float, thrust: float) -> None:
        """Hold body rates (rad/s) with collective ``thrust`` (N)."""
        self.mode = RATES
        self._rate_sp = (float(p), float(q), float(r))
        self._thrust_sp = float(thrust)

    @property
    def position_setpoint(self) -> tuple[float, float, float]:
        """Target of position mode, world frame, m."""
        return self._pos_sp

    @property
    def yaw_setpoint(self) -> float:
        """Heading held in position and velocity modes, rad."""
        return self._yaw_sp

    @yaw_setpoint.setter
    def yaw_setpoint(self, yaw: float) -> None:
        self._yaw_sp = float(yaw)
        self._yaw_cs = (math.cos(self._yaw_sp), math.sin(self._yaw_sp))

    @property
    def max_speed_xy(self) -> float:
        return self.limits.max_speed_xy

    @max_speed_xy.setter
    def max_speed_xy(self, value: float) -> None:
        self.limits = replace(self.limits, max_speed_xy=float(value))

    # --- control law ---------------------------------------------------------------------------
    def update(self, quad: Quadrotor) -> tuple[float, float, float, float]:
        """One control period: read ``quad``'s state, return the four motor thrusts (N)."""
        dt = self.dt
        px, py, pz, qw, qx, qy, qz, vx, vy, vz, wp, wq, wr = quad.state_list()
        # Current body z axis in the world frame (third column of R).
        b3x = 2.0 * (qx * qz + qw * qy)
        b3y = 2.0 * (qy * qz - qw * qx)
        b3z = 1.0 - 2.0 * (qx * qx + qy * qy)
        mode = self.mode

        if mode == RATES:
            rsp_p, rsp_q, rsp_r = self._rate_sp
            thrust = self._thrust_sp
        else:
            if mode == ATTITUDE:
                roll, pitch, yaw = self._att_sp
                cr, sr = math.cos(roll), math.sin(roll)
                cp, sp = math.cos(pitch), math.sin(pitch)
                cy, sy = math.cos(yaw), math.sin(yaw)
                xdx, xdy, xdz = cy * cp, sy * cp, -sp
                ydx, ydy, ydz = cy * sp * sr - sy * cr, sy * sp * sr + cy * cr, cp * sr
                zdx, zdy, zdz = cy * sp * cr + sy * sr, sy * sp * cr - cy * sr, cp * cr
                thrust = self._thrust_sp
            else:
                vmax_xy, vmax_up, vmax_down = self._lvel
                # Position -> velocity setpoint.
                if mode == POSITION:
                    sx, sy_, sz = self._pos_sp
                    kxy, kz = self._kpos
                    cvx, cvy, cvz = kxy * (sx - px), kxy * (sy_ - py), kz * (sz - pz)
                else:
                    cvx, cvy, cvz = self._vel_sp
                hs2 = cvx * cvx + cvy * cvy
                if hs2 > vmax_xy * vmax_xy:
                    s = vmax_xy / math.sqrt(hs2)
                    cvx *= s
                    cvy *= s
                cvz = -vmax_down if cvz < -vmax_down else (vmax_up if cvz > vmax_up else cvz)
                self.velocity_setpoint = (cvx, cvy, cvz)
                # Velocity PID -> acceleration setpoint (D on the measured acceleration).
                kp, ki, kd, kpz, kiz, kdz = self._kvel
                ex, ey, ez = cvx - vx, cvy - vy, cvz - vz
                vp = self._v_prev
                self._v_prev = (vx, vy, vz)
                vi = self._vi
                ax = kp * ex + vi[0]
                ay = kp * ey + vi[1]
                az = kpz * ez + vi[2]
                if vp is not None:
                    ax -= kd * (vx - vp[0]) / dt
                    ay -= kd * (vy - vp[1]) / dt
                    az -= kdz * (vz - vp[2]) / dt
                # Thrust vector with vertical priority, tilt and thrust limits.
                tmax, tmin, tan_tilt, imax = self._lthrust
                m = self.mass
                fz = m * (az + self.gravity)
                sat_z = fz > tmax or fz < tmin
                fz = tmin if fz < tmin else (tmax if fz > tmax else fz)
                fx, fy = m * ax, m * ay
                fh2 = fx * fx + fy * fy
                fh_max = min(fz * tan_tilt, math.sqrt(max(tmax * tmax - fz * fz, 0.0)))
                sat_xy = fh2 > fh_max * fh_max
                if sat_xy:
                    s = fh_max / math.sqrt(fh2)
                    fx *= s
                    fy *= s
                self.acceleration_setpoint = (fx / m, fy / m, fz / m - self.gravity)
                # Integrate (conditional anti-windup: frozen while the axis saturates).
                if not sat_xy:
                    i0, i1 = vi[0] + ki * ex * dt, vi[1] + ki * ey * dt
                    vi[0] = -imax if i0 < -imax else (imax if i0 > imax else i0)
                    vi[1] = -imax if i1 < -imax else (imax if i1 > imax else i1)
                if not sat_z:
                    i2 = vi[2] + kiz * ez * dt
                    vi[2] = -imax if i2 < -imax else (imax if i2 > imax else i2)
                # Desired attitude: body z along the thrust vector, heading yaw_sp.
                fn = math.sqrt(fx * fx + fy * fy + fz * fz)
                zdx, zdy, zdz = fx / fn, fy / fn, fz / fn
                cy, sy = self._yaw_cs
                # y_d = z_d x (cos, sin, 0), normalised; x_d = y_d x z_d.
                ydx, ydy, ydz = -zdz * sy, zdz * cy, zdx * sy - zdy * cy
                n = math.sqrt(ydx * ydx + ydy * ydy + ydz * ydz)
                ydx, ydy, ydz = ydx / n, ydy / n, ydz / n
                xdx = ydy * zdz - ydz * zdy
                xdy = ydz * zdx - ydx * zdz
                xdz = ydx * zdy - ydy * zdx
                # Collective: thrust vector projected on the current body z.
                thrust = fx * b3x + fy * b3y + fz * b3z
                if thrust < 0.0:
                    thrust = 0.0
            # Attitude P on the quaternion error q_e = q^-1 * q_d (shortest way, any angle):
            # desired rate = gain * 2 * vec(q_e), in the body frame.
            tr = xdx + ydy + zdz
            if tr > 0.0:
                k = 0.5 / math.sqrt(tr + 1.0)
                dw, dx, dy, dz = 0.25 / k, (ydz - zdy) * k, (zdx - xdz) * k, (xdy - ydx) * k
            elif xdx > ydy and xdx > zdz:
                k = 0.5 / math.sqrt(1.0 + xdx - ydy - zdz)
                dw, dx, dy, dz = (ydz - zdy) * k, 0.25 / k, (ydx + xdy) * k, (zdx + xdz) * k
            elif ydy > zdz:
                k = 0.5 / math.sqrt(1.0 + ydy - xdx - zdz)
                dw, dx, dy, dz = (zdx - xdz) * k, (ydx + xdy) * k, 0.25 / k, (zdy + ydz) * k
            else:
                k = 0.5 / math.sqrt(1.0 + zdz - xdx - ydy)
                dw, dx, dy, dz = (xdy - ydx) * k, (zdx + xdz) * k, (zdy + ydz) * k, 0.25 / k
            ew = qw * dw + qx * dx + qy * dy + qz * dz
            erx = qw * dx - qx * dw - qy * dz + qz * dy
            ery = qw * dy + qx * dz - qy * dw - qz * dx
            erz = qw * dz - qx * dy + qy * dx - qz * dw
            if ew < 0.0:
                erx, ery, erz = -erx, -ery, -erz
            krp, kyaw = self._katt
            mrp, myaw = self._lrate[0], self._lrate[1]
            rsp_p, rsp_q, rsp_r = 2.0 * krp * erx, 2.0 * krp * ery, 2.0 * kyaw * erz
            rsp_p = -mrp if rsp_p < -mrp else (mrp if rsp_p > mrp else rsp_p)
            rsp_q = -mrp if rsp_q < -mrp else (mrp if rsp_q > mrp else rsp_q)
            rsp_r = -myaw if rsp_r < -myaw else (myaw if rsp_r > myaw else rsp_r)
        self.rate_setpoint = (rsp_p, rsp_q, rsp_r)
        self.thrust_setpoint = thrust

        # Rate PID -> angular acceleration -> torque (+ gyroscopic term w x Jw).
        kp, ki, kd, kpy, kiy = self._krate
        ep, eq, er = rsp_p - wp, rsp_q - wq, rsp_r - wr
        ri = self._ri
        alp = kp * ep + ri[0]
        alq = kp * eq + ri[1]
        alr = kpy * er + ri[2]
        wprev = self._w_prev
        self._w_prev = (wp, wq)
        if kd and wprev is not None:
            alp -= kd * (wp - wprev[0]) / dt
            alq -= kd * (wq - wprev[1]) / dt
        jx, jy, jz = self.inertia
        tx = jx * alp + wq * wr * (jz - jy)
        ty = jy * alq + wr * wp * (jx - jz)
        tz = jz * alr + wp * wq * (jy - jx)
        self.torque_setpoint = (tx, ty, tz)

        # Mixer: collective + roll/pitch first, yaw in the remaining headroom.
        fmax = self.max_motor_thrust
        m0, m1, m2, m3 = self._mix
        r0 = m0[0] * tx + m0[1] * ty
        r1 = m1[0] * tx + m1[1] * ty
        r2 = m2[0] * tx + m2[1] * ty
        r3 = m3[0] * tx + m3[1] * ty
        rmin, rmax = min(r0, r1, r2, r3), max(r0, r1, r2, r3)
        sat = False
        if rmax - rmin > fmax:
            s = fmax / (rmax - rmin)
            r0, r1, r2, r3, rmin, rmax = r0 * s, r1 * s, r2 * s, r3 * s, rmin * s, rmax * s
            sat = True
        base = 0.25 * thrust
        if base < -rmin:
            base, sat = -rmin, True
        elif base > fmax - rmax:
            base, sat = fmax - rmax, True
        f0, f1, f2, f3 = base + r0, base + r1, base + r2, base + r3
        y0, y1, y2, y3 = m0[2] * tz, m1[2] * tz, m2[2] * tz, m3[2] * tz
        # Largest yaw fraction s in [0, 1] keeping every motor inside [0, fmax].
        s = 1.0
        for f, y in ((f0, y0), (f1, y1), (f2, y2), (f3, y3)):
            if f + y > fmax:
                s = min(s, (fmax - f) / y)
            elif f + y < 0.0:
                s = min(s, -f / y)
        if s < 1.0:
            s = max(s, 0.0)
            sat = True
        self.saturated = sat
        # Rate integrators, frozen while the mixer saturates.
        if not sat:
            imax = self._lrate[2]
            i0, i1, i2 = ri[0] + ki * ep * dt, ri[1] + ki * eq * dt, ri[2] + kiy * er * dt
            ri[0] = -imax if i0 < -imax else (imax if i0 > imax else i0)
            ri[1] = -imax if i1 < -imax else (imax if i1 > imax else i1)
            ri[2] = -imax if i2 < -imax else (imax if i2 > imax else i2)
        return (f0 + s * y0, f1 + s * y1, f2 + s * y2, f3 + s * y3)

    def run(
        self,
        quad: Quadrotor,
        duration: float,
        callback: Callable[[Quadrotor, FlightController], bool | None] | None = None,
    ) -> int:
        """Fly ``quad`` for ``duration`` s (whole control periods); return the periods flown.

        ``callback(quad, controller)`` runs after each period; returning True stops early.
        Also stops when the vehicle crashes.
        """
        n = self.substeps
        periods = round(duration / self.dt)
        update, step = self.update, quad.step
        for k in range(periods):
            step(update(quad), n)
            if quad._crashed or (callback is not None and callback(quad, self)):
                return k + 1
        return periods
