"""MuJoCo quadrotor with motor lag, airspeed drag, ground effect, rangefinders and crash detection.

The vehicle is ``models/quadrotor/model.xml`` (constants and sources: its README). MuJoCo
integrates the rigid body, the contacts and the motor lag (``filterexact`` actuator dynamics whose
time constant this wrapper switches between spin-up and spin-down at each command). This wrapper
adds the aerodynamics MuJoCo does not have, as ``xfrc_applied`` forces recomputed at every
:meth:`Quadrotor.step` call from the airspeed ``velocity - wind``:

* rotor drag (PX4 Gazebo motor model): ``-k_d * sum(omega_i) * v_perp``, with ``omega_i`` the
  rotor speed from the lagged thrust and ``v_perp`` the airspeed component in the rotor plane;
* body drag: quadratic, per body axis, ``-0.5 * rho * CdA_j * |v_b| * v_b_j``;
* ground effect (Cheeseman and Bennett 1955): thrust times ``1 / (1 - (R / 4h)^2)``, ``h`` the
  rotor-plane height over whatever surface lies below (one ``mj_ray`` along the downward beam),
  clamped at ``h >= R / 2`` (gain 1.33) and ignored beyond ``10 R`` (gain < 0.07 %).

Per-step work reuses preallocated views of ``MjData``; no numpy array is allocated per step.
Sensors are evaluated only when read (``lazy_sensors``, default) from the kinematics MuJoCo computed
at the start of the last physics step, exactly what its own sensor stage would give, so
:meth:`Quadrotor.ranges` describes the state one physics step (``dt``) before the current one.
The wrapper owns the model: it sets the sensor disable flag and switches the motor time constants
in ``model.actuator_dynprm``; give each :class:`Quadrotor` its own ``MjModel``.

Over 400 lines on purpose: one vehicle model whose MJCF, motors, drag, ground effect and
rangefinders read and write the same MuJoCo state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mfrl.resources import data_dir

__all__ = ["DEFAULT_MODEL", "N_RANGEFINDERS", "Quadrotor", "QuadrotorParams"]

#: The default model: the vehicle over a floor.
DEFAULT_MODEL = data_dir("models") / "quadrotor" / "scene.xml"
#: Eight horizontal beams (body azimuth 0, 45, ..., 315 degrees, counter-clockwise) and one down.
N_RANGEFINDERS = 9


@dataclass(frozen=True)
class QuadrotorParams:
    """Constants the wrapper adds to the MJCF model (mass, inertia, geometry come from the model).

    Defaults: PX4 Iris SITL model, see ``models/quadrotor/README.md``.
    """

    thrust_constant: float = 5.84e-6  # k_f, N / (rad/s)^2
    tau_up: float = 0.0125  # motor time constant, spin-up, s
    tau_down: float = 0.025  # motor time constant, spin-down, s
    rotor_drag_coefficient: float = 1.75e-4  # k_d, N / ((rad/s) (m/s)), per rotor
    body_drag_area: tuple[float, float, float] = (0.02, 0.02, 0.05)  # Cd*A per body axis, m^2
    air_density: float = 1.225  # kg / m^3
    rotor_radius: float = 0.127  # m (10 inch propeller)
    ground_effect: bool = True
    rotor_height: float = 0.075  # rotor plane above the downward rangefinder site, m
    range_max: float = 6.0  # m; no return reads range_max
    max_landing_speed: float = 1.0  # m/s; faster floor contact is a crash
    min_landing_cos_tilt: float = 0.866  # cos 30 deg; more tilted floor contact is a crash


def _yaw_quat(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(0.5 * yaw), 0.0, 0.0, math.sin(0.5 * yaw))


class Quadrotor:
    """One quadrotor in a MuJoCo model; owns the ``MjModel`` and ``MjData``.

    Args:
        model: an ``MjModel``, or a path to an MJCF file (default :data:`DEFAULT_MODEL`). A
            composed scene works as long as it holds the vehicle (names may carry ``prefix``).
        prefix: name prefix of the vehicle's elements in a composed model (e.g. ``"quad/"``).
        params: aerodynamic and motor constants.
        range_noise: standard deviation of the Gaussian rangefinder noise, m.
        range_dropout: probability that a reading is lost (reads ``range_max``).
        thrust_noise: relative standard deviation of per-command motor thrust noise (default 0).
        seed: seed of the two ``numpy.random.Generator`` streams, thrust noise (``rng``) and
            rangefinder noise; equal seeds give identical trajectories and readings.
        timestep: override the model's physics time step, s.
        lazy_sensors: disable MuJoCo's per-step sensor stage and evaluate the sensors only when
            read (:meth:`ranges`, :meth:`update_sensors`). The nine ray casts are a third of
            the cost of a physics step in a scene with 20 obstacles.
    """

    def __init__(
        self,
        model: mujoco.MjModel | str | Path | None = None,
        *,
        prefix: str = "",
        params: QuadrotorParams | None = None,
        range_noise: float = 0.0,
        range_dropout: float = 0.0,
        thrust_noise: float = 0.0,
        seed: int | None = None,
        timestep: float | None = None,
        lazy_sensors: bool = True,
    ):
        if model is None:
            model = DEFAULT_MODEL
        if not isinstance(model, mujoco.MjModel):
            model = mujoco.MjModel.from_xml_path(str(model))
        if timestep is not None:
            model.opt.timestep = timestep
        self.model: mujoco.MjModel = model
        self.lazy_sensors = bool(lazy_sensors)
        sensor_bit = int(mujoco.mjtDisableBit.mjDSBL_SENSOR)
        if self.lazy_sensors:
            model.opt.disableflags |= sensor_bit
        self._flags_on = int(model.opt.disableflags) & ~sensor_bit
        self._flags_off = self._flags_on | sensor_bit
        self._opt = model.opt
        self._sensor_time = -1.0
        self._sensor_vel = False
        self.data: mujoco.MjData = mujoco.MjData(model)
        self.params = p = params or QuadrotorParams()
        if not 0.0 <= range_dropout <= 1.0:
            raise ValueError(f"range_dropout must be in [0, 1], got {range_dropout}")
        if range_noise < 0 or thrust_noise < 0:
            raise ValueError("noise standard deviations must be non-negative")
        self.range_noise = float(range_noise)
        self.range_dropout = float(range_dropout)
        self.thrust_noise = float(thrust_noise)
        self._seed(seed)

        m, d = self.model, self.data
        self.body_id = m.body(prefix + "quadrotor").id
        jnt = m.body_jntadr[self.body_id]
        if jnt < 0 or m.jnt_type[jnt] != mujoco.mjtJoint.mjJNT_FREE:
            raise ValueError(f"body '{prefix}quadrotor' has no free joint")
        qa, va = m.jnt_qposadr[jnt], m.jnt_dofadr[jnt]
        self._qpos = d.qpos[qa : qa + 7]
        self._qvel = d.qvel[va : va + 6]
        self._position_view = self._qpos[:3].view()
        self._position_view.flags.writeable = False
        self._xfrc = d.xfrc_applied[self.body_id]

        ids = [m.actuator(f"{prefix}motor_{i}").id for i in range(4)]
        if ids != list(range(ids[0], ids[0] + 4)):
            raise ValueError("the four motor actuators must be consecutive")
        a0 = ids[0]
        if any(m.actuator_dyntype[i] != mujoco.mjtDyn.mjDYN_FILTEREXACT for i in ids):
            raise ValueError("motor actuators need dyntype='filterexact'")
        self._ctrl = d.ctrl[a0 : a0 + 4]
        adr = int(m.actuator_actadr[a0])
        self._act = d.act[adr : adr + 4]
        self._dynprm = m.actuator_dynprm[a0 : a0 + 4, 0]
        self.max_thrust = float(m.actuator_ctrlrange[a0, 1])
        #: Motor positions (x, y) in the body frame and yaw moment per newton of thrust.
        self.motor_xy = np.array([m.site_pos[m.actuator_trnid[i, 0]][:2] for i in ids], dtype=float)
        self.motor_yaw_moment = m.actuator_gear[a0 : a0 + 4, 5].copy()

        sens = [m.sensor(f"{prefix}range_{i}").id for i in range(N_RANGEFINDERS)]
        adr = [int(m.sensor_adr[s]) for s in sens]
        if adr != list(range(adr[0], adr[0] + N_RANGEFINDERS)):
            raise ValueError("the nine rangefinder sensors must be consecutive")
        self._range_slice = slice(adr[0], adr[0] + N_RANGEFINDERS)

        # Vehicle geoms: every geom of the vehicle's subtree.
        root = self.body_id
        in_tree = np.zeros(m.nbody, dtype=bool)
        for b in range(m.nbody):
            c = b
            while c > 0 and c != root:
                c = m.body_parentid[c]
            in_tree[b] = c == root
        self._is_vehicle = in_tree[m.geom_bodyid]
        self._is_foot = np.array(
            [self._is_vehicle[g] and "foot" in (m.geom(g).name or "") for g in range(m.ngeom)]
        )
        # Floor: upward-facing planes that belong to static bodies.
        mujoco.mj_forward(m, d)
        self._is_floor = (
            (m.geom_type == mujoco.mjtGeom.mjGEOM_PLANE)
            & (m.body_weldid[m.geom_bodyid] == 0)
            & (d.geom_xmat[:, 8] > 0.99)
        )

        self.mass = float(m.body_subtreemass[self.body_id])
        self.inertia = m.body_inertia[self.body_id].copy()
        self.gravity = float(-m.opt.gravity[2])
        self.hover_thrust = self.mass * self.gravity / 4.0

        self._krd = p.rotor_drag_coefficient / math.sqrt(p.thrust_constant)
        self._tau = (p.tau_up, p.tau_down)
        cda = p.body_drag_area
        self._bdrag = tuple(0.5 * p.air_density * c for c in cda)
        self._ge_min_h = 0.5 * p.rotor_radius
        self._ge_r4sq = (p.rotor_radius / 4.0) ** 2
        self._ge_max_h = 10.0 * p.rotor_radius  # above this the thrust gain is below 0.07 %
        self._ray_pnt = d.site_xpos[m.sensor_objid[sens[-1]]]
        self._ray_vec = np.zeros(3)
        self._ray_geom = np.zeros(1, dtype=np.int32)
        self._wind = (0.0, 0.0, 0.0)
        self._crashed = False
        self._before = (0.0, 1.0)
        self.crash_geom = -1  #: the non-vehicle geom of the first crash contact, -1 if none
        self.reset()

    # --- setup ---------------------------------------------------------------------------------
    @property
    def dt(self) -> float:
        """Physics time step, s."""
        return float(self.model.opt.timestep)

    @property
    def wind(self) -> np.ndarray:
        """Air velocity in the world frame, m/s; drag acts on ``velocity - wind``."""
        return np.array(self._wind)

    @wind.setter
    def wind(self, value: Sequence[float] | np.ndarray) -> None:
        wx, wy, wz = (float(v) for v in value)
        self._wind = (wx, wy, wz)

    def reset(
        self,
        position: Sequence[float] | np.ndarray = (0.0, 0.0, 1.0),
        yaw: float = 0.0,
        *,
        velocity: Sequence[float] | np.ndarray | None = None,
        motor_thrust: float | None = None,
        seed: int | None = None,
    ) -> None:
        """Place the vehicle at rest at ``position`` with heading ``yaw`` (rad).

        Motors start at ``motor_thrust`` newtons each (default: hover thrust, for a start in
        flight; 0 for a start on the ground). ``seed`` reseeds the noise generators. The wind
        is kept.
        """
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        self._qpos[:3] = position
        self._qpos[3:] = _yaw_quat(yaw)
        if velocity is not None:
            self._qvel[:3] = velocity
        t = self.hover_thrust if motor_thrust is None else float(motor_thrust)
        self._act[:] = min(max(t, 0.0), self.max_thrust)
        self._ctrl[:] = self._act
        if seed is not None:
            self._seed(seed)
        self._crashed = False
        self._before = (0.0, 1.0)
        self.crash_geom = -1
        self._sensor_time = -1.0
        mujoco.mj_forward(m, d)

    def _seed(self, seed: int | None) -> None:
        thrust, ranges = np.random.SeedSequence(seed).spawn(2)
        #: Generator of the thrust noise (the rangefinder noise has a stream of its own).
        self.rng = np.random.default_rng(thrust)
        self._range_rng = np.random.default_rng(ranges)
        self._noise_rows: list[list[float]] = []
        self._drop_rows: list[list[float]] = []
        self._noise_next = 0

    # --- stepping ------------------------------------------------------------------------------
    def step(self, motor_commands: Sequence[float] | np.ndarray, n: int = 1) -> None:
        """Advance ``n`` physics steps with the four motor thrust commands (N) held.

        MuJoCo clamps the commands to ``[0, max_thrust]``; the actual thrusts lag them. The drag
        and ground-effect forces are recomputed once per call, so keep ``n * dt`` short (<= 10 ms).
        """
        p = self.params
        c0, c1, c2, c3 = motor_commands
        if self.thrust_noise:
            e0, e1, e2, e3 = self.rng.normal(0.0, self.thrust_noise, 4).tolist()
            c0, c1, c2, c3 = c0 * (1.0 + e0), c1 * (1.0 + e1), c2 * (1.0 + e2), c3 * (1.0 + e3)
        a0, a1, a2, a3 = self._act.tolist()
        tu, td = self._tau
        self._dynprm[:] = (
            tu if c0 > a0 else td,
            tu if c1 > a1 else td,
            tu if c2 > a2 else td,
            tu if c3 > a3 else td,
        )
        self._ctrl[:] = (c0, c1, c2, c3)

        # Aerodynamics from the current state.
        _, _, _, qw, qx, qy, qz = self._qpos.tolist()
        vx, vy, vz, _, _, _ = self._qvel.tolist()
        wx, wy, wz = self._wind
        ux, uy, uz = vx - wx, vy - wy, vz - wz  # airspeed, world frame
        # Rotation body -> world (columns are the body axes).
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        # Airspeed in the body frame.
        bx = r00 * ux + r10 * uy + r20 * uz
        by = r01 * ux + r11 * uy + r21 * uz
        bz = r02 * ux + r12 * uy + r22 * uz
        speed = math.sqrt(bx * bx + by * by + bz * bz)
        # Rotor drag on the in-plane airspeed (sum of rotor speeds), quadratic body drag.
        sqrt = math.sqrt
        krd = self._krd * (sqrt(a0) + sqrt(a1) + sqrt(a2) + sqrt(a3))
        kx, ky, kz = self._bdrag
        fx = -(krd + kx * speed) * bx
        fy = -(krd + ky * speed) * by
        fz = -kz * speed * bz
        if p.ground_effect:
            # Height over whatever lies below: one ray along the downward rangefinder beam.
            # Ray origin: the site as of the last physics step (no copy); direction: body -z now.
            vec = self._ray_vec
            vec[:] = (-r02, -r12, -r22)
            h = mujoco.mj_ray(
                self.model, self.data, self._ray_pnt, vec, None, 1, self.body_id, self._ray_geom
            )
            h += p.rotor_height
            if p.rotor_height <= h < self._ge_max_h:
                h = max(h, self._ge_min_h)
                fz += (a0 + a1 + a2 + a3) * (1.0 / (1.0 - self._ge_r4sq / (h * h)) - 1.0)
        self._xfrc[:3] = (
            r00 * fx + r01 * fy + r02 * fz,
            r10 * fx + r11 * fy + r12 * fz,
            r20 * fx + r21 * fy + r22 * fz,
        )
        self._before = (vx * vx + vy * vy + vz * vz, r22)
        mujoco.mj_step(self.model, self.data, n)
        if self.data.ncon and not self._crashed:
            self._check_contacts()

    def _check_contacts(self) -> None:
        d, p = self.data, self.params
        g = d.contact.geom[: d.ncon]
        veh = self._is_vehicle[g]
        mine = veh[:, 0] ^ veh[:, 1]
        if not mine.any():
            return
        g = g[mine]
        other = np.where(self._is_vehicle[g[:, 0]], g[:, 1], g[:, 0])
        own = np.where(self._is_vehicle[g[:, 0]], g[:, 0], g[:, 1])
        bad = ~self._is_floor[other]
        if not bad.any():
            # Floor contact: a crash unless on the feet, slow and nearly upright.
            speed2, cos_tilt = self._before
            rough = speed2 > p.max_landing_speed**2 or cos_tilt < p.min_landing_cos_tilt
            bad = ~self._is_foot[own] | rough
        if bad.any():
            self._crashed = True
            self.crash_geom = int(other[np.argmax(bad)])

    def crashed(self) -> bool:
        """True once the vehicle touched anything but the floor, or hit the floor hard.

        Touching a non-floor geom is always a crash. Floor contact is a gentle landing if only
        the feet touch, the speed before the step was at most ``max_landing_speed`` and the
        vehicle was tilted less than 30 degrees. Latched until :meth:`reset`.
        """
        return self._crashed

    # --- state ---------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        return float(self.data.time)

    @property
    def position(self) -> np.ndarray:
        """Centre of mass in the world frame, m."""
        return self._qpos[:3].copy()

    @property
    def position_view(self) -> np.ndarray:
        """Centre of mass in the world frame, m, as a live read-only view (no copy): for loops
        that read it every control period."""
        return self._position_view

    @property
    def height(self) -> float:
        """Height of the centre of mass above the world's ``z = 0``, m."""
        return float(self._qpos[2])

    @property
    def velocity(self) -> np.ndarray:
        """Linear velocity in the world frame, m/s."""
        return self._qvel[:3].copy()

    @property
    def quaternion(self) -> np.ndarray:
        """Attitude quaternion ``(w, x, y, z)``, body to world."""
        return self._qpos[3:].copy()

    @property
    def rotation(self) -> np.ndarray:
        """Rotation matrix body to world (columns: body axes in the world frame)."""
        r = np.empty(9)
        mujoco.mju_quat2Mat(r, self._qpos[3:])
        return r.reshape(3, 3)

    @property
    def euler(self) -> np.ndarray:
        """``(roll, pitch, yaw)`` in radians, ZYX convention."""
        w, x, y, z = self._qpos[3:].tolist()
        roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
        pitch = math.asin(max(-1.0, min(1.0, 2.0 * (w * y - z * x))))
        yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
        return np.array([roll, pitch, yaw])

    @property
    def body_rates(self) -> np.ndarray:
        """Angular velocity in the body frame ``(p, q, r)``, rad/s."""
        return self._qvel[3:].copy()

    @property
    def motor_thrusts(self) -> np.ndarray:
        """Actual (lagged) thrust of the four motors, N."""
        return self._act.copy()

    def state_list(self) -> list[float]:
        """``[x, y, z, qw, qx, qy, qz, vx, vy, vz, p, q, r]`` as floats (fast, for controllers)."""
        return self._qpos.tolist() + self._qvel.tolist()

    # --- sensors -------------------------------------------------------------------------------
    def update_sensors(self) -> None:
        """Bring all of ``data.sensordata`` up to date (a no-op unless ``lazy_sensors``).

        Like MuJoCo's own sensor stage it describes the state at the start of the last physics
        step.
        """
        if self.lazy_sensors:
            self._evaluate_sensors(velocity=True)

    def _evaluate_sensors(self, velocity: bool = False) -> None:
        d = self.data
        if d.time == self._sensor_time and (self._sensor_vel or not velocity):
            return
        m, opt = self.model, self._opt
        opt.disableflags = self._flags_on
        mujoco.mj_sensorPos(m, d)
        if velocity:
            mujoco.mj_sensorVel(m, d)
        opt.disableflags = self._flags_off
        self._sensor_time = d.time
        self._sensor_vel = velocity

    def _true_list(self) -> list[float]:
        if self.lazy_sensors:
            self._evaluate_sensors()
        rmax = self.params.range_max
        raw = self.data.sensordata[self._range_slice].tolist()
        return [rmax if (v < 0.0 or v > rmax) else v for v in raw]

    def true_ranges(self) -> np.ndarray:
        """The nine noiseless rangefinder distances, m; no hit reads ``range_max``."""
        return np.array(self._true_list())

    def ranges(self) -> np.ndarray:
        """The nine rangefinder readings, m: noise on hits, dropouts read ``range_max``.

        Order: body azimuth 0, 45, ..., 315 degrees (counter-clockwise from forward), then down.
        Readings are clipped to ``[0, range_max]``. The noise comes from its own stream, drawn
        in blocks, so it does not depend on how much thrust noise was drawn.
        """
        r = self._true_list()
        sigma, p = self.range_noise, self.range_dropout
        if not (sigma or p):
            return np.array(r)
        i = self._noise_next
        if i >= len(self._noise_rows):
            self._refill_noise()
            i = 0
        self._noise_next = i + 1
        rmax = self.params.range_max
        out = []
        for v, e, u in zip(r, self._noise_rows[i], self._drop_rows[i], strict=True):
            if u < p:
                v = rmax
            elif v < rmax:
                v += sigma * e
                v = 0.0 if v < 0.0 else (rmax if v > rmax else v)
            out.append(v)
        return np.array(out)

    def _refill_noise(self, rows: int = 256) -> None:
        g = self._range_rng
        self._noise_rows = g.standard_normal((rows, N_RANGEFINDERS)).tolist()
        self._drop_rows = g.random((rows, N_RANGEFINDERS)).tolist()
