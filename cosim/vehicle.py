"""A rigid quarter vehicle carrying the tire at its rim (ISO 8855 axes: X forward, Z up).

Bodies and coordinates
    sprung mass m_s at height z_s; unsprung mass m_u (wheel carrier, hub, brake and rim;
    the tire's own mass is in the tire model) at the rim centre, height z_u; both move
    forward together at x, v_x; the wheel spins about +Y (forward rolling is
    omega > 0) by the angle theta with the spin inertia I_w of rim, hub and brake.
Forces
    suspension spring k and damper c between the masses; gravity; the force and moment
    of the tire on the rim (its Z force on the unsprung mass, its X force on the whole
    quarter vehicle when the speed is driven, its Y moment on the spin); a drive
    (> 0) or brake (< 0) torque T(t) on the spin.  The rim's X, Y forces and X, Z moments
    are carried by the (rigid) vehicle.
Forward speed
    prescribed (``speed`` a number or a function of time), or driven (``speed=None``):
    (m_s + m_u) dv_x/dt = F_x.
Latch
    the drop test holds the suspension at its static length until the tire touches the
    road (state entry LATCH = 1): the spring's preload is then carried by the latch, an
    internal force, and the two masses fall together at -g, a consistent start (released
    from a hoist, a real car's wheel hangs on its rebound stop; at the static length the
    landing is the static load case).  The master opens the latch after the first step
    in which the road pushes on the tire (:meth:`QuarterCar.unlatch_on_contact`).

Default parameters: a passenger-car front corner loading the default 225/45 R17 tire
(load index 91: 615 kg, 6.0 kN, ETRTO) to about 90 % of its rated load: m_s = 500 kg,
m_u = 45 kg, with the tire's 9 kg 5.4 kN on the road.  Body bounce at 1.2 Hz and a
damping ratio of 0.3, in the ranges that Gillespie (Fundamentals of Vehicle Dynamics,
SAE 1992, ch. 5: ride frequencies 1-1.5 Hz, damping ratios 0.2-0.4) gives for passenger
cars: k = m_s (2 pi 1.2 Hz)^2 = 28.4 kN/m, c = 2 0.3 sqrt(k m_s) = 2.26 kN s/m.
Spin inertia of rim, hub and brake disc I_w = 0.6 kg m^2 (our estimate for a 17-inch
alloy wheel with a 300 mm disc; the tire's 0.8 kg m^2 is in the tire model).
"""
from dataclasses import dataclass, replace

import numpy as np
from tire_core.settings import STANDARD_GRAVITY

#: standard gravity [m/s^2] (:data:`tire_core.settings.STANDARD_GRAVITY`, ISO 80000-3)
GRAVITY = STANDARD_GRAVITY

#: state layout (LATCH: 1 while the suspension is latched at its length, else 0)
ZS, VS, ZU, VU, X, VX, TH, OM, LATCH = range(9)


@dataclass
class QuarterCar:
    """Parameters of the quarter vehicle (SI units); see the module docstring."""
    sprung_mass: float = 500.0            # m_s [kg]
    unsprung_mass: float = 45.0           # m_u [kg]
    spring: float = 28.4e3                # k [N/m]
    damper: float = 2.26e3                # c [N s/m]
    spin_inertia: float = 0.6             # I_w [kg m^2]
    speed: object = 20 / 3.6              # v_x [m/s], a function of t, or None (driven)
    torque: object = 0.0                  # drive/brake torque [N m], or a function of t
    body_height: float = 0.3              # z_s - z_u at static equilibrium [m]
    gravity: float = GRAVITY
    substeps: int = 8                     # RK4 steps per communication step

    def __post_init__(self):
        for name in ("sprung_mass", "unsprung_mass", "spring", "spin_inertia"):
            v = getattr(self, name)
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"quarter car {name} = {v!r} must be finite and > 0")
        for name in ("damper", "gravity", "body_height"):
            v = getattr(self, name)
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"quarter car {name} = {v!r} must be finite and >= 0")
        if int(self.substeps) < 1:
            raise ValueError(f"substeps = {self.substeps!r} must be >= 1")

    def with_(self, **kw):
        return replace(self, **kw)

    @property
    def weight(self):
        """(m_s + m_u) g: the static load of the quarter vehicle on its rim [N]."""
        return (self.sprung_mass + self.unsprung_mass) * self.gravity

    @property
    def free_length(self):
        """Spring length at zero force, so that the static deflection carries m_s g."""
        return self.body_height + self.sprung_mass * self.gravity / self.spring

    def prescribed_speed(self, t):
        if self.speed is None:
            return None
        return float(self.speed(t)) if callable(self.speed) else float(self.speed)

    def drive_torque(self, t):
        return float(self.torque(t)) if callable(self.torque) else float(self.torque)

    # -- equations of motion -------------------------------------------------------------
    def initial_state(self, rim_height, speed=None, omega=0.0, x=0.0, body_offset=0.0, latched=False):
        """Static equilibrium of the suspension at the rim height (the tire's static force
        must carry the weight), moving forward at ``speed`` with spin ``omega``;
        ``latched``: the suspension held at that length until the tire touches (the
        drop)."""
        v = self.prescribed_speed(0.0) if speed is None else speed
        y = np.zeros(9)
        y[LATCH] = 1.0 if latched else 0.0
        y[ZS] = rim_height + self.body_height + body_offset
        y[ZU] = rim_height
        y[X] = x
        y[VX] = 0.0 if v is None else v
        y[OM] = omega
        return y

    def suspension_force(self, y):
        """Force of the suspension on the sprung mass, upwards [N]."""
        return self.spring * (self.free_length - (y[ZS] - y[ZU])) + self.damper * (y[VU] - y[VS])

    def rates(self, t, y, force, moment):
        f = self.suspension_force(y)
        d = np.zeros(y.shape[0])
        d[ZS] = y[VS]
        d[ZU] = y[VU]
        if y.shape[0] > LATCH and y[LATCH] > 0.5:
            # latched: one rigid body, the latch carries what the spring and damper do not
            d[VS] = d[VU] = force[2] / (self.sprung_mass + self.unsprung_mass) - self.gravity
        else:
            d[VS] = f / self.sprung_mass - self.gravity
            d[VU] = (force[2] - f) / self.unsprung_mass - self.gravity
        v = self.prescribed_speed(t)
        if v is None:
            d[X] = y[VX]
            d[VX] = force[0] / (self.sprung_mass + self.unsprung_mass)
        else:
            d[X] = v
            d[VX] = 0.0
        d[TH] = y[OM]
        d[OM] = (moment[1] + self.drive_torque(t)) / self.spin_inertia
        return d

    def advance(self, t, y, h, load):
        """Integrate over [t, t + h] (classical Runge-Kutta, ``substeps`` steps) with the
        tire's force and moment ``load(s) -> (F, M)`` for s in [t, t + h].  Returns the
        new state and the mean linear and angular velocity of the rim over the step."""
        n = int(self.substeps)
        dt = h / n
        y = np.array(y, float)
        y0 = y.copy()
        for k in range(n):
            s = t + k * dt
            k1 = self.rates(s, y, *load(s))
            k2 = self.rates(s + dt / 2, y + dt / 2 * k1, *load(s + dt / 2))
            k3 = self.rates(s + dt / 2, y + dt / 2 * k2, *load(s + dt / 2))
            k4 = self.rates(s + dt, y + dt * k3, *load(s + dt))
            y = y + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        v = self.prescribed_speed(t + h)
        if v is not None:
            y[VX] = v
        return y, mean_rim_velocity(y0, y, h)

    @staticmethod
    def unlatch_on_contact(y, contact_force):
        """The state after a step: the latch opened once the road pushes on the tire
        (``contact_force``, the total road force on the tire; not the rim force, which
        in the air is the tire's small inertia reaction and not zero)."""
        if y.shape[0] > LATCH and y[LATCH] > 0.5 and contact_force[2] > 0.0:
            y = y.copy()
            y[LATCH] = 0.0
        return y

    def accelerations(self, t, y, force, moment):
        """(sprung, unsprung) vertical accelerations [m/s^2]."""
        d = self.rates(t, y, force, moment)
        return d[VS], d[VU]


def mean_rim_velocity(y0, y1, h):
    """Rim velocity (3,) and spin rate (3,) that carry the rim from y0 to y1 in h."""
    return (np.array([(y1[X] - y0[X]) / h, 0.0, (y1[ZU] - y0[ZU]) / h]),
            np.array([0.0, (y1[TH] - y0[TH]) / h, 0.0]))


def rim_pose(y):
    """Rim position, unit quaternion (e0 first), velocity and angular velocity of state y."""
    half = 0.5 * y[TH]
    return (np.array([y[X], 0.0, y[ZU]]), np.array([np.cos(half), 0.0, np.sin(half), 0.0]),
            np.array([y[VX], 0.0, y[VU]]), np.array([0.0, y[OM], 0.0]))
