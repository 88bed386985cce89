"""The co-simulation master: a quarter vehicle and a tire exchanging rim motion and rim
force at fixed communication points.

Communication times are ``t_k = t0 + k H`` from an integer counter (halved steps add
``m H / 2^j`` within an interval, counted the same way), never a running sum.

Coupling (the vehicle integrates over a step with the tire's force as a function of
time; the tire extrapolates the rim pose over the step from the inputs it is given):

``"jacobi"``
    both from the values at ``t_k``: the vehicle with the tire force held constant,
    the tire with the rim pose and velocities at ``t_k``.
``"gauss-seidel"``
    the vehicle first, with the tire force extrapolated linearly from the last two
    communication points; then the tire, with the vehicle's rim state at ``t_{k+1}``
    and the FMU's ``rim.extrapolation = "end"``, so that its rim ends exactly where the
    vehicle's rim ends (iterated steps likewise).
``iterate=True``
    after either, the step is repeated from ``t_k`` (the tire rolled back with
    get/set FMU state) with the vehicle driven by the tire force interpolated linearly
    between ``t_k`` and the tire's latest answer at ``t_{k+1}``, until that answer changes
    by less than ``tol`` (relative to the quarter vehicle's weight) between iterations.

A step the tire discards (fmi2Discard) is rolled back and retried as two halves, down to
``max_halvings`` levels; then the run stops with :class:`CosimError` saying where.
"""
import time
from dataclasses import dataclass, field

import numpy as np
from tire_core.settings import VERTICAL_STIFFNESS_GUESS

from .vehicle import OM, VX, X, ZS, ZU, rim_pose, mean_rim_velocity  # noqa: F401 (re-exported)

COUPLINGS = ("jacobi", "gauss-seidel")


class CosimError(RuntimeError):
    """The co-simulation could not go on; the message says where and why."""


@dataclass
class Record:
    """Time histories at the communication points (SI units, global frame)."""
    columns: dict = field(default_factory=dict)

    def add(self, **values):
        for k, v in values.items():
            self.columns.setdefault(k, []).append(v)

    def array(self, name):
        return np.asarray(self.columns[name], float)

    def __len__(self):
        return len(next(iter(self.columns.values()), []))

    def write_csv(self, path):
        names = list(self.columns)
        data = np.column_stack([np.asarray(self.columns[n], float) for n in names])
        np.savetxt(path, data, delimiter=",", header=",".join(names), comments="", fmt="%.10g")
        return path


COLUMNS = {"t": "t [s]", "x": "x [m]", "vx": "v_x [m/s]", "zs": "z_s [m]", "zu": "z_u [m]", "omega": "omega [rad/s]",
           "as": "a_s [m/s^2]", "au": "a_u [m/s^2]", "Fx": "Fx [N]", "Fy": "Fy [N]", "Fz": "Fz [N]",
           "Mx": "Mx [N m]", "My": "My [N m]", "Mz": "Mz [N m]", "contact_Fz": "contact Fz [N]",
           "deflection": "tire deflection [m]", "suspension": "suspension force [N]",
           "newton": "Newton iterations", "coupling": "coupling iterations", "h": "step [s]"}


class Master:
    """Couples a :class:`~cosim.vehicle.QuarterCar` and a tire (:mod:`cosim.tires`).

    Parameters
    ----------
    vehicle : QuarterCar
    tire : FmuTire or DirectTire (not yet initialized)
    step : float
        Communication step H [s].
    coupling : "jacobi" or "gauss-seidel"
    iterate : bool
        Iterate each step until the interface force converges (see module docstring).
    tol : float
        Interface tolerance of the iteration, relative to the vehicle's weight.
    max_iterations : int
        Coupling iterations per step at most (the last one is accepted with a warning
        count in ``unconverged``).
    max_halvings : int
        Halvings of a discarded step before the run stops.
    """

    def __init__(self, vehicle, tire, step=1e-3, coupling="gauss-seidel", iterate=False, tol=1e-3, max_iterations=10,
                 max_halvings=4):
        if coupling not in COUPLINGS:
            raise ValueError(f"coupling {coupling!r} is not one of {COUPLINGS}")
        if not np.isfinite(step) or step <= 0:
            raise ValueError(f"communication step {step!r} must be finite and > 0 [s]")
        if not np.isfinite(tol) or tol <= 0:
            raise ValueError(f"coupling tolerance {tol!r} must be finite and > 0")
        self.vehicle, self.tire = vehicle, tire
        self.H, self.coupling, self.iterate = float(step), coupling, bool(iterate)
        # Gauss-Seidel and iterated steps know the vehicle's rim at the end of the step
        # before the tire steps: the tire is then given that state, with the FMU's
        # rim.extrapolation = "end", and its rim ends exactly where the vehicle's does
        params = getattr(tire, "parameters", None)
        if params is not None and (coupling == "gauss-seidel" or iterate):
            params.setdefault("rim.extrapolation", "end")
        self.end_inputs = params is not None and params.get("rim.extrapolation") == "end"
        self.tol, self.max_iterations, self.max_halvings = float(tol), int(max_iterations), int(max_halvings)
        self.record = Record()
        self.discards = 0
        self.unconverged = 0
        self.coupling_iterations = 0
        self.steps = 0
        self.wall = 0.0           # wall time of run() [s]
        self.tire_wall = 0.0      # of it inside the tire [s]

    # -- set-up ---------------------------------------------------------------------------
    def initialize(self, speed=None, x0=0.0, drop_height=None, omega=None, t0=0.0, ground=0.0, say=None):
        """Start the tire and the vehicle together.

        Default: static equilibrium, the tire pressed statically with the weight of the
        quarter vehicle (the tire finds the rim height).  With ``drop_height`` [m]: at rest
        in the air, the tread that far above the road (height ``ground`` under the
        wheel), the suspension latched at its static length until the tire touches
        (:mod:`cosim.vehicle`, "Latch"): the vehicle falls at -g from a consistent start.  ``say(text)``, if given, is told what each stage
        is before it starts.  The spin starts at free rolling, ``v / (R0 - d/3)``, with the unloaded
        radius R0 from a first initialization of the tire in the air (then reset) and
        the static deflection d estimated with the stiffness guess of
        :data:`tire_core.settings.VERTICAL_STIFFNESS_GUESS`, 250 N/mm (or ``omega`` if
        given).
        """
        v = self.vehicle.prescribed_speed(t0) if speed is None else speed
        v = 0.0 if (v is None or drop_height is not None) else float(v)
        self.t0 = float(t0)
        say = say or (lambda text: None)
        q = [1.0, 0.0, 0.0, 0.0]
        say("tire: first initialization, in the air, for the unloaded radius (mesh, numba kernels compiled or "
            "loaded from the cache, inflation) ...")
        probe = self.tire.initialize([x0, 0.0, ground + 2.0], q, [0, 0, 0], [0, 0, 0], t0=t0)
        R0 = probe["unloaded_radius"]
        self.tire.reset()
        W = self.vehicle.weight
        w = v / (R0 - W / VERTICAL_STIFFNESS_GUESS / 3.0) if omega is None else float(omega)
        veh = self.vehicle
        if drop_height is None:
            say(f"tire: initialization on the road (inflation, press-down to the quarter vehicle's weight "
                f"{W:.0f} N) ...")
            out = self.tire.initialize([x0, 0.0, ground + R0], q, [v, 0, 0], [0, w, 0], t0=t0, vertical_load=W)
            z = out["rim_height"]
            offset = 0.0
        else:
            say(f"tire: initialization {float(drop_height) * 1e3:g} mm above the road (inflation) ...")
            z = ground + R0 + float(drop_height)
            out = self.tire.initialize([x0, 0.0, z], q, [v, 0, 0], [0, w, 0], t0=t0)
            offset = 0.0
        self.unloaded_radius = R0
        self.y = self.vehicle.initial_state(z, speed=v, omega=w, x=x0, body_offset=offset,
                                            latched=drop_height is not None)
        self.out = out
        self.prev_force = out["force"].copy()
        self.prev_moment = out["moment"].copy()
        self.k = 0
        self._record(self.t0, self.y, out, 0, self.H)
        return self

    # -- stepping -------------------------------------------------------------------------
    def _load(self, t, h, F0, M0, F1, M1):
        """Tire force and moment over [t, t+h] as a function of time: linear from (F0, M0)
        at t to (F1, M1) at t + h (a constant when they are equal)."""
        def load(s):
            a = (s - t) / h
            return F0 + a * (F1 - F0), M0 + a * (M1 - M0)
        return load

    def _try(self, t, h, hprev):
        """One step of size h from t; returns True, or False when the tire discarded it
        (the tire is then back at t and the vehicle untouched)."""
        veh, tire = self.vehicle, self.tire
        y0 = self.y
        F0, M0 = self.out["force"], self.out["moment"]
        if self.coupling == "gauss-seidel" and hprev > 0:
            # linear extrapolation from the last two communication points
            F1 = F0 + (F0 - self.prev_force) * h / hprev
            M1 = M0 + (M0 - self.prev_moment) * h / hprev
        else:
            F1, M1 = F0, M0
        saved = tire.get_state() if self.iterate else None
        try:
            its = 0
            while True:
                its += 1
                y1, _ = veh.advance(t, y0, h, self._load(t, h, F0, M0, F1, M1))
                tire.set_inputs(*rim_pose(y1 if self.end_inputs else y0))
                if not tire.step(t, h):
                    return False
                out = tire.outputs()
                if not self.iterate:
                    break
                err = float(np.abs(out["force"] - F1).max()) / veh.weight
                F1, M1 = out["force"], out["moment"]
                if err <= self.tol:
                    break
                if its >= self.max_iterations:
                    self.unconverged += 1
                    break
                tire.set_state(saved)
            if self.iterate and its > 1:
                # the vehicle's last pass used the previous answer: redo it with the final one
                y1, _ = veh.advance(t, y0, h, self._load(t, h, F0, M0, out["force"], out["moment"]))
        finally:
            if saved is not None:
                tire.free_state(saved)
        self.coupling_iterations += its
        self.prev_force, self.prev_moment = F0.copy(), M0.copy()
        self.y, self.out = veh.unlatch_on_contact(y1, out["contact_force"]), out
        self._last_its = its
        return True

    def _interval(self, t, h, level, hprev):
        """Advance over [t, t + h], halving where the tire discards."""
        if self._try(t, h, hprev):
            self.steps += 1
            self._record(t + h, self.y, self.out, self._last_its, h)
            return h
        self.discards += 1
        if level >= self.max_halvings:
            raise CosimError(f"the tire discarded the step at t = {t:.6g} s even at {h:.3g} s "
                             f"({self.max_halvings} halvings of {self.H:g} s); last log: "
                             f"{getattr(self.tire, 'log', [])[-1:]}")
        hp = self._interval(t, 0.5 * h, level + 1, hprev)
        return self._interval(t + 0.5 * h, 0.5 * h, level + 1, hp)

    def run(self, t_end, progress=None, stop=None):
        """Run on to ``t_end``: to communication point ``round((t_end - t0) / H)`` from
        the current one (so ``run`` may be called again to go on).  ``stop(record)``, if
        given, is asked after each step and ends the run early when it returns True
        (``self.stopped`` says so)."""
        n = int(round((t_end - self.t0) / self.H)) - self.k
        if n < 1:
            raise ValueError(f"t_end = {t_end!r} is less than one step {self.H:g} s after t = "
                             f"{self.t0 + self.k * self.H:g} s")
        w = time.perf_counter()
        tire0 = self.tire.wall
        hprev = getattr(self, "_hprev", 0.0)
        self.stopped = False
        for _ in range(n):
            t = self.t0 + self.k * self.H
            hprev = self._interval(t, self.H, 0, hprev)
            self.k += 1
            if progress is not None:
                progress(1)
            if stop is not None and stop(self.record):
                self.stopped = True
                break
        self._hprev = hprev
        self.wall += time.perf_counter() - w
        self.tire_wall += self.tire.wall - tire0
        return self.record

    def _record(self, t, y, out, its, h):
        veh = self.vehicle
        a_s, a_u = veh.accelerations(t, y, out["force"], out["moment"])
        F, M = out["force"], out["moment"]
        c = COLUMNS
        self.record.add(**{c["t"]: t, c["x"]: y[X], c["vx"]: y[VX], c["zs"]: y[ZS], c["zu"]: y[ZU],
                           c["omega"]: y[OM], c["as"]: a_s, c["au"]: a_u, c["Fx"]: F[0], c["Fy"]: F[1],
                           c["Fz"]: F[2], c["Mx"]: M[0], c["My"]: M[1], c["Mz"]: M[2],
                           c["contact_Fz"]: out["contact_force"][2], c["deflection"]: out["deflection"],
                           c["suspension"]: veh.suspension_force(y), c["newton"]: out["iterations"],
                           c["coupling"]: its, c["h"]: h})

    def timing(self):
        """Wall time of the run, of it inside the tire, and the master's share."""
        return {"wall": self.wall, "tire": self.tire_wall,
                "master_share": max(0.0, 1.0 - self.tire_wall / self.wall) if self.wall else float("nan")}


__all__ = ["Master", "CosimError", "Record", "COLUMNS", "mean_rim_velocity"]
