"""A seeded wind field: steady wind, random 1-cosine gusts and Dryden turbulence (docs/wind.md).

    field = WindField(WindParams(speed=3.0, turbulence=7.7), dt=0.01, seed=0)
    quad.wind = field.step()          # once per control period: world-frame (wx, wy, wz), m/s

The wind is the sum of

* a steady wind of ``speed`` m/s blowing *toward* ``direction_deg`` (counter-clockwise from +x,
  east; 90 = toward north);
* discrete gusts, full 1-cosine pulses ``v(t) = A/2 (1 - cos(2 pi t / T))`` for ``0 <= t <= T``
  (peak ``A`` = ``gust_amplitude`` at ``T/2``, ``T`` = ``gust_duration``), starting at the times
  of a Poisson process of ``gust_rate`` per second, each blowing horizontally toward the mean
  direction plus a uniform angle in [-45, 45] degrees (any direction if there is no steady wind);
  overlapping gusts add;
* Dryden turbulence after MIL-F-8785C (low altitude): forming filters on white noise,

      H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + (L_u / V) s)
      H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) (L_v / V) s) / (1 + (L_v / V) s)^2
      H_w(s) = sigma_w sqrt(L_w / (pi V)) (1 + sqrt(3) (L_w / V) s) / (1 + (L_w / V) s)^2

  with, for the height h in feet (clamped to 10 .. 1000 ft),
  ``L_w = h``, ``L_u = L_v = h / (0.177 + 0.000823 h)^1.2``, ``sigma_w = 0.1 W20``,
  ``sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4`` (W20 = ``turbulence``, the wind
  speed at 20 ft). ``u`` is along the mean wind, ``v`` to its left, ``w`` up. ``V``, the speed at
  which the frozen field is carried past the vehicle, is the steady wind speed, at least
  :data:`MIN_ADVECTION` (a hovering vehicle sees the air move at the wind speed).

The filters are discretised exactly at the field's ``dt``: for each filter ``x' = A x + B n`` with
unit white noise ``n``, ``x_{k+1} = e^{A dt} x_k + chol(Q_d) e_k``, ``Q_d`` from Van Loan's
method, and the output gain is set so the stationary standard deviation is exactly ``sigma`` (the
Dryden spectra have variance ``sigma^2``), whatever ``dt`` is. Filters start in their
stationary distribution, so there is no warm-up transient.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from scipy.linalg import cholesky, expm, solve_continuous_lyapunov

__all__ = ["FT", "MIN_ADVECTION", "DrydenTurbulence", "WindField", "WindParams", "dryden_params"]

FT = 0.3048  # metres per foot
#: Lowest advection speed V of the frozen turbulence field, m/s.
MIN_ADVECTION = 1.0
#: Half width of the spread of gust directions about the mean wind, rad.
GUST_SPREAD = math.radians(45.0)
_BLOCK = 512  # white-noise samples drawn at a time


#: Config key of each :class:`WindParams` field whose key is not the field's name.
CONFIG_KEYS = {"speed": "wind_speed", "direction_deg": "wind_direction_deg"}


@dataclass(frozen=True)
class WindParams:
    """Parameters of a :class:`WindField` (the ``wind_*``, ``gust_*``, ``turbulence`` keys)."""

    speed: float = 3.0  # steady wind, m/s
    direction_deg: float = 0.0  # direction the wind blows toward, deg CCW from +x (east)
    gust_amplitude: float = 2.0  # peak speed of a 1-cosine gust, m/s
    gust_rate: float = 0.05  # mean gusts per second (Poisson)
    gust_duration: float = 2.0  # length of a gust, s
    turbulence: float = 7.7  # Dryden W20, wind speed at 20 ft, m/s (15 kt: "light"; 0: none)
    altitude: float = 1.0  # flight height for the Dryden scale lengths, m

    def __post_init__(self) -> None:
        for key in ("speed", "gust_amplitude", "gust_rate", "turbulence", "altitude"):
            if not getattr(self, key) >= 0:
                raise ValueError(f"{key} must be >= 0, got {getattr(self, key)}")
        if not self.gust_duration > 0:
            raise ValueError(f"gust_duration must be > 0, got {self.gust_duration}")
        if not math.isfinite(self.direction_deg):
            raise ValueError(f"direction_deg must be finite, got {self.direction_deg}")

    @classmethod
    def from_keys(cls, keys: Any, altitude: float) -> WindParams:
        """The parameters named by a config's wind keys (attributes ``wind_speed``,
        ``wind_direction_deg``, ``gust_*``, ``turbulence``: a rung config, GPQ's ``mujoco``
        table), at flight ``altitude`` m."""
        names = [f.name for f in fields(cls) if f.name != "altitude"]
        return cls(altitude=altitude, **{n: getattr(keys, CONFIG_KEYS.get(n, n)) for n in names})


def dryden_params(w20: float, altitude: float) -> tuple[np.ndarray, np.ndarray]:
    """MIL-F-8785C low-altitude intensities ``(sigma_u, sigma_v, sigma_w)`` (m/s) and scale
    lengths ``(L_u, L_v, L_w)`` (m) for ``w20`` m/s at ``altitude`` m (clamped to 10..1000 ft)."""
    h = min(max(altitude / FT, 10.0), 1000.0)
    k = 0.177 + 0.000823 * h
    sigma_w = 0.1 * w20
    sigma_uv = sigma_w / k**0.4
    L_uv = h / k**1.2 * FT
    return np.array([sigma_uv, sigma_uv, sigma_w]), np.array([L_uv, L_uv, h * FT])


class _ExactFilter:
    """A linear forming filter driven by unit white noise, discretised exactly at ``dt``,
    scaled to the stationary output standard deviation ``sigma``."""

    def __init__(self, A: np.ndarray, B: np.ndarray, C: np.ndarray, sigma: float, dt: float):
        n = len(A)
        Q = np.outer(B, B)
        P = solve_continuous_lyapunov(A, -Q)  # stationary state covariance, unit noise
        self.gain = sigma / math.sqrt(float(C @ P @ C)) if sigma > 0 else 0.0
        # Van Loan: expm([[-A, Q], [0, A^T]] dt) = [[., F12], [0, F22]]; Phi = F22^T, Qd = Phi F12.
        M = np.zeros((2 * n, 2 * n))
        M[:n, :n], M[:n, n:], M[n:, n:] = -A, Q, A.T
        F = expm(M * dt)
        Phi = F[n:, n:].T
        Qd = Phi @ F[:n, n:]
        Qd = 0.5 * (Qd + Qd.T)
        self.Phi = Phi
        self.L = cholesky(Qd + 1e-15 * np.eye(n), lower=True)
        self.P_chol = cholesky(P + 1e-15 * np.eye(n), lower=True)
        self.C = C * self.gain
        self.n = n


def _first_order(tau: float, sigma: float, dt: float) -> _ExactFilter:
    """``1 / (1 + tau s)`` (the Dryden u filter), state-space ``x' = -x/tau + n/tau``."""
    return _ExactFilter(np.array([[-1.0 / tau]]), np.array([1.0 / tau]), np.array([1.0]), sigma, dt)


def _second_order(tau: float, sigma: float, dt: float) -> _ExactFilter:
    """``(1 + sqrt(3) tau s) / (1 + tau s)^2`` (the Dryden v and w filters), controllable form."""
    A = np.array([[0.0, 1.0], [-1.0 / tau**2, -2.0 / tau]])
    B = np.array([0.0, 1.0])
    C = np.array([1.0 / tau**2, math.sqrt(3.0) / tau])
    return _ExactFilter(A, B, C, sigma, dt)


class DrydenTurbulence:
    """Dryden turbulence ``(u, v, w)`` in the mean-wind frame, one sample per :meth:`step`."""

    def __init__(
        self,
        sigma: np.ndarray,
        length: np.ndarray,
        airspeed: float,
        dt: float,
        rng: np.random.Generator,
    ):
        if not airspeed > 0 or not dt > 0:
            raise ValueError("airspeed and dt must be > 0")
        self.sigma = np.asarray(sigma, dtype=float)
        self.length = np.asarray(length, dtype=float)
        self.airspeed = float(airspeed)
        self.dt = float(dt)
        tau = self.length / self.airspeed
        self._filters = (
            _first_order(tau[0], self.sigma[0], dt),
            _second_order(tau[1], self.sigma[1], dt),
            _second_order(tau[2], self.sigma[2], dt),
        )
        fu, fv, fw = self._filters
        # Plain floats for the per-step update (faster than numpy on 1-2 element states).
        self._u = (float(fu.Phi[0, 0]), float(fu.L[0, 0]), float(fu.C[0]))
        self._v = tuple(float(x) for x in (*fv.Phi.ravel(), *fv.L.ravel(), *fv.C))
        self._w = tuple(float(x) for x in (*fw.Phi.ravel(), *fw.L.ravel(), *fw.C))
        self.reset(rng)

    def reset(self, rng: np.random.Generator) -> None:
        """Draw the filter states from their stationary distribution."""
        self._rng = rng
        self._noise: list[list[float]] = []
        self._next = 0
        xs = [f.P_chol @ rng.standard_normal(f.n) for f in self._filters]
        self._xu = float(xs[0][0])
        self._xv = [float(x) for x in xs[1]]
        self._xw = [float(x) for x in xs[2]]

    def output(self) -> tuple[float, float, float]:
        """The current ``(u, v, w)``, m/s."""
        cu = self._u[2]
        v, w = self._v, self._w
        return (
            cu * self._xu,
            v[8] * self._xv[0] + v[9] * self._xv[1],
            w[8] * self._xw[0] + w[9] * self._xw[1],
        )

    def step(self) -> tuple[float, float, float]:
        """Advance by ``dt``; return ``(u, v, w)``, m/s."""
        i = self._next
        if i >= len(self._noise):
            self._noise = self._rng.standard_normal((_BLOCK, 5)).tolist()
            i = 0
        self._next = i + 1
        e0, e1, e2, e3, e4 = self._noise[i]
        a, b, _ = self._u
        self._xu = a * self._xu + b * e0
        for x, c, (n0, n1) in ((self._xv, self._v, (e1, e2)), (self._xw, self._w, (e3, e4))):
            x0, x1 = x
            # c = (Phi00, Phi01, Phi10, Phi11, L00, L01, L10, L11, C0, C1); L is lower triangular.
            x[0] = c[0] * x0 + c[1] * x1 + c[4] * n0
            x[1] = c[2] * x0 + c[3] * x1 + c[6] * n0 + c[7] * n1
        return self.output()

    def sample(self, n: int) -> np.ndarray:
        """``n`` consecutive steps as an ``(n, 3)`` array (for statistics and plots)."""
        return np.array([self.step() for _ in range(n)])


class WindField:
    """Steady wind + 1-cosine gusts + Dryden turbulence, advanced ``dt`` per :meth:`step`.

    ``seed`` seeds one generator; gust times and directions and the turbulence noise have
    streams of their own. :meth:`reset` restarts the clock (and reseeds if given a seed).
    """

    def __init__(self, params: WindParams | None = None, dt: float = 0.01, seed: int | None = None):
        if not dt > 0:
            raise ValueError(f"dt must be > 0, got {dt}")
        self.params = p = params or WindParams()
        self.dt = float(dt)
        theta = math.radians(p.direction_deg)
        self._dir = (math.cos(theta), math.sin(theta))
        self._mean = (p.speed * self._dir[0], p.speed * self._dir[1], 0.0)
        sigma, length = dryden_params(p.turbulence, p.altitude)
        self.sigma, self.length = sigma, length
        self.airspeed = max(p.speed, MIN_ADVECTION)
        self._seq = np.random.SeedSequence(seed)
        self.turbulence: DrydenTurbulence | None = None
        gust_rng, turb_rng = self._streams()
        if p.turbulence > 0:
            self.turbulence = DrydenTurbulence(sigma, length, self.airspeed, self.dt, turb_rng)
        self._start(gust_rng)

    def _streams(self) -> tuple[np.random.Generator, np.random.Generator]:
        gust, turb = self._seq.spawn(2)
        return np.random.default_rng(gust), np.random.default_rng(turb)

    def _start(self, gust_rng: np.random.Generator) -> None:
        self._gust_rng = gust_rng
        self.time = 0.0
        self._gusts: list[tuple[float, float, float]] = []  # (onset, cos, sin)
        self._next_gust = self._next_onset(0.0)
        self._value = self._evaluate((0.0, 0.0, 0.0))

    def reset(self, seed: int | None = None) -> None:
        """Restart the clock and the gusts; a ``seed`` reseeds every stream."""
        if seed is not None:
            self._seq = np.random.SeedSequence(seed)
        gust_rng, turb_rng = self._streams()
        if self.turbulence is not None:
            self.turbulence.reset(turb_rng)
        self._start(gust_rng)

    @property
    def mean(self) -> np.ndarray:
        """The steady wind, world frame, m/s."""
        return np.array(self._mean)

    @property
    def value(self) -> np.ndarray:
        """The wind at the current time, world frame, m/s."""
        return np.array(self._value)

    def _next_onset(self, after: float) -> float:
        """The onset of the gust after the one at ``after`` (exponential intervals)."""
        p = self.params
        if p.gust_rate <= 0 or p.gust_amplitude <= 0:
            return math.inf
        return after + float(self._gust_rng.exponential(1.0 / p.gust_rate))

    def gust(self) -> tuple[float, float]:
        """The horizontal gust velocity at the current time, m/s."""
        p = self.params
        t, T, half = self.time, p.gust_duration, 0.5 * p.gust_amplitude
        gx = gy = 0.0
        live = []
        for g in self._gusts:
            s = t - g[0]
            if s > T:
                continue
            live.append(g)
            m = half * (1.0 - math.cos(2.0 * math.pi * s / T))
            gx += m * g[1]
            gy += m * g[2]
        self._gusts = live
        return gx, gy

    def _evaluate(self, turb: tuple[float, float, float]) -> tuple[float, float, float]:
        gx, gy = self.gust()
        c, s = self._dir
        u, v, w = turb
        mx, my, _ = self._mean
        return (mx + gx + c * u - s * v, my + gy + s * u + c * v, w)

    def step(self) -> tuple[float, float, float]:
        """Advance by ``dt``; return the wind ``(wx, wy, wz)`` in the world frame, m/s."""
        self.time += self.dt
        while self.time >= self._next_gust:
            onset = self._next_gust
            if self.params.speed > 0:
                a = math.atan2(self._dir[1], self._dir[0])
                a += float(self._gust_rng.uniform(-GUST_SPREAD, GUST_SPREAD))
            else:
                a = float(self._gust_rng.uniform(-math.pi, math.pi))
            self._gusts.append((onset, math.cos(a), math.sin(a)))
            self._next_gust = self._next_onset(onset)
        turb = self.turbulence.step() if self.turbulence is not None else (0.0, 0.0, 0.0)
        self._value = self._evaluate(turb)
        return self._value
