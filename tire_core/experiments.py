"""The paper's static experiments on a tire (section 4.2 Fig. 2, section 5 Fig. 4-5).

* :func:`inflate` -- static inflation from 0 to p in load steps, beads held by the rim;
* :func:`press` -- from the inflated state, the rim is lowered under displacement control
  onto a road (flat ground or a cleat), pressure held; the force-deflection curve is the
  vertical force the tire puts on the rim against the rim travel since first contact.

Both are thin callers of :class:`~tire_core.tire_on_rim.TireOnRim`; the pressure acts on
the cavity closed by the rim band (:class:`~tire_core.settings.PressureSettings`).
"""
import numpy as np

from .errors import ModelError
from .road import Cleat, Flat, make_road
from .settings import ContactSettings, PressureSettings, Settings
from .tire_on_rim import PressResult, TireOnRim, inflate, rim_constraints  # noqa: F401 (re-exported)

#: contact pressure per unit penetration [N/m^3] (:class:`~tire_core.settings.ContactSettings`)
DEFAULT_PENALTY = ContactSettings().penalty
#: contact points per element edge (2 = the paper's nodal rule)
DEFAULT_CONTACT_POINTS = ContactSettings().points_per_edge


def lowest_point(tire, state):
    """Lowest point of the outer surface chi = phi + h/2 d: (x, y, z) [m]."""
    chi = tire.outer_surface(state.X, state.D)
    k = int(np.argmin(chi[:, 2]))
    return chi[k]


def press(tire, pressure, road="flat", deflection=0.035, steps=14, penalty=DEFAULT_PENALTY,
          contact_points=DEFAULT_CONTACT_POINTS, inflated=None, progress=None, keep_states=False):
    """Press the inflated tire onto a road by lowering the rim.

    Parameters
    ----------
    tire : Tire
    pressure : float
        Inflation pressure [Pa], held during the press-down.
    road : "flat", "cleat", a Road or a road dict
        The road is placed so that it first touches the inflated tire (the cleat under
        the lowest point), and the deflection is counted from there.
    deflection : float
        Rim travel [m].
    steps : int
        Output points; the solver subdivides as needed.
    inflated : StaticResult, optional
        A previous :func:`inflate` at this pressure, to skip it.
    progress : callable, optional
        ``progress(fraction)`` after each converged increment.

    Returns
    -------
    PressResult
    """
    if not np.isfinite(deflection) or deflection <= 0:
        raise ModelError(f"deflection {deflection!r} must be finite and > 0 [m]")
    rig = TireOnRim(tire, Settings(pressure=PressureSettings(pressure), gravity=0.0,
                                   contact=ContactSettings(contact_points, penalty)))
    if inflated is None:
        rig.inflate()
    else:
        rig.use_inflated(inflated)
    st0 = rig.inflated.state
    low = lowest_point(tire, st0)
    if isinstance(road, str) and road in ("flat", "cleat"):
        road = Flat(low[2]) if road == "flat" else Cleat(x=low[0], z0=low[2] - 0.010)
    rig.set_road(make_road(road))
    return rig.press(st0, deflection, steps, keep_states=keep_states, progress=progress)
