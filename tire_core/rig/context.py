"""The rig's context: one tire, its settings, and the static states every measurement
shares (inflations and press-down curves, computed once per pressure)."""
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConvergenceError, ModelError
from ..experiments import lowest_point
from ..road import Flat
from ..rolling import ROLLING_SETTINGS
from ..settings import TIRE_CORE_MESH
from ..tire import Tire, build_tire
from ..tire_on_rim import TireOnRim, inflate

#: the rig's default mesh (elements around, across): tire_core's standalone mesh
#: (TIRE_CORE_MESH, 96 x 20), the whole rig in about 2.5 minutes on one core
#: (bench/bench_rig.py); 48 x 10 takes 25 s, with the footprint length resolved to one
#: element (43 mm) only and the modes 1-3 % higher
RIG_MESH = (TIRE_CORE_MESH.n_around, TIRE_CORE_MESH.n_across)
#: the rig's time step in rolling runs [s] (the FMU's default on 2026-12-16; it is now
#: 4e-4, tire_core.settings.COSIM_SETTINGS)
RIG_DT = 2e-4


@dataclass
class RigSettings:
    """What every measurement of the rig shares (SI units).

    ``base`` are the :class:`~tire_core.settings.Settings` of the rolling runs
    (default :data:`~tire_core.rolling.ROLLING_SETTINGS`: no gravity, the fixed axle
    carries the tire); the pressure of each measurement is set on top of it.  A
    :class:`Rig` puts its tire's own settings (the definition's ``[settings]``,
    :attr:`tire_core.tire.Tire.settings`) under ``changes``: :meth:`over_tire`.
    """
    base: object = field(default_factory=lambda: ROLLING_SETTINGS)
    dt: float = RIG_DT                  # rolling time step [s]
    inflation_steps: int = 4            # load steps of a static inflation
    press_depth: float = 0.045          # largest rim travel of a press-down [m]
    press_steps: int = 15               # output points of a press-down
    changes: dict = field(default_factory=dict)     # dotted settings changed in ``base`` (recorded in rig.json)
    tire_settings: dict = field(default_factory=dict)   # of these, the tire definition's own (its [settings])

    @classmethod
    def with_settings(cls, changes, base=None, **kw):
        """RigSettings whose ``base`` (default :data:`~tire_core.rolling.ROLLING_SETTINGS`)
        has the dotted ``changes``, e.g. ``{"viscoelastic.loss_factor": 0.15, "damping":
        0.0}`` for the viscoelastic rubber law instead of Kelvin-Voigt; the changes are
        kept for the JSON."""
        base = ROLLING_SETTINGS if base is None else base
        changes = dict(changes)
        return cls(base=base.with_(**changes), changes=changes, **kw)

    def over_tire(self, tire_settings):
        """These settings over a tire's own, ``{dotted name: value}`` (its definition's
        ``[settings]``): ``base`` with the tire's settings, then with ``changes`` again,
        so that the user's explicit settings win; ``changes`` then holds both (the
        tire's and the user's, as rig.json records them).  ``self`` when the tire has
        none."""
        tire_settings = dict(tire_settings or {})
        if not tire_settings:
            return self
        base = self.base.with_(**tire_settings).with_(**self.changes)
        return replace(self, base=base, changes={**tire_settings, **self.changes}, tire_settings=tire_settings)

    def settings(self, pressure):
        """The Settings of a run at ``pressure`` [Pa]."""
        return self.base.with_(**{"pressure.inflation": float(pressure)})


class Rig:
    """A tire on the virtual test rig.

    Parameters
    ----------
    tire : Tire, or a tire definition (TOML path, TireDefinition, None for the bundled one)
    mesh : (n_around, n_across), used when ``tire`` is not a Tire (default :data:`RIG_MESH`)
    settings : RigSettings, optional
        The user's; the tire's own settings (its definition's ``[settings]``) go under
        them (:meth:`RigSettings.over_tire`).

    The inflated states (:meth:`inflated`) and the press-down curves onto flat ground
    (:meth:`press_curve`) are kept per pressure, so the measurements share them.
    """

    def __init__(self, tire=None, mesh=RIG_MESH, settings=None, size=None):
        if not isinstance(tire, Tire):
            tire = build_tire(tire, size, int(mesh[0]), int(mesh[1]))
        self.tire = tire
        self.config = (RigSettings() if settings is None else settings).over_tire(tire.settings)
        self._inflated = {}
        self._press = {}

    @property
    def mesh(self):
        return (self.tire.n_around, self.tire.n_across)

    def describe(self):
        """The tire and mesh, for the JSON."""
        t, m = self.tire, self.tire.model
        return {"name": t.definition.name, "size": str(t.definition.size), "source": t.definition.source,
                "mesh [around x across]": list(self.mesh), "elements": int(m.n_elements), "unknowns": int(m.n_dof),
                "mass [kg]": t.mass(), "reference outer radius [m]": t.outer_radius}

    def inflated(self, pressure):
        """The static inflation to ``pressure`` [Pa] (StaticResult; kept)."""
        key = float(pressure)
        if key not in self._inflated:
            res = inflate(self.tire, key, steps=self.config.inflation_steps)
            if not res.converged:
                raise ConvergenceError(f"inflation to {key:g} Pa failed: {res.message}")
            self._inflated[key] = res
        return self._inflated[key]

    def on_rim(self, pressure):
        """A :class:`~tire_core.tire_on_rim.TireOnRim` at ``pressure``, inflated (from the
        kept inflation), over flat ground touching its lowest point."""
        tor = TireOnRim(self.tire, self.config.settings(pressure))
        tor.use_inflated(self.inflated(pressure))
        tor.set_road(Flat(float(lowest_point(self.tire, tor.inflated.state)[2])))
        return tor

    def press_curve(self, pressure, depth=None, steps=None, keep_states=False):
        """The press-down onto flat ground from first contact, ``depth`` [m] of rim
        travel (default the settings'): a :class:`~tire_core.tire_on_rim.PressResult`
        (kept per pressure, depth and steps)."""
        depth = self.config.press_depth if depth is None else float(depth)
        steps = self.config.press_steps if steps is None else steps
        key = (float(pressure), depth, steps if isinstance(steps, int) else tuple(steps), bool(keep_states))
        if key not in self._press:
            tor = self.on_rim(pressure)
            res = tor.press(tor.inflated.state, depth, steps, keep_states=keep_states)
            res.ground = float(tor.road.params[0])
            res.unloaded_radius = tor.unloaded_radius
            self._press[key] = res
        return self._press[key]

    def deflection_at(self, pressure, load):
        """Rim travel [m] from first contact at which the static vertical force on flat
        ground is ``load`` [N] (interpolated on the press-down curve)."""
        res = self.press_curve(pressure)
        d, f = res.deflection, res.force[:, 2]
        # the rising part of the curve (a coarse mesh's tread can buckle far above the loads of interest)
        up = np.flatnonzero(np.diff(f) <= 0)
        if up.size:
            d, f = d[:up[0] + 1], f[:up[0] + 1]
        if load > f[-1]:
            raise ModelError(f"load {load:g} N is above the press-down's {f[-1]:.0f} N at {d[-1] * 1e3:.0f} mm "
                             f"({res.message}); raise RigSettings.press_depth")
        return float(np.interp(load, f, d))


def as_rig(obj, mesh=RIG_MESH):
    """A :class:`Rig` from a Rig, a Tire, or a tire definition."""
    return obj if isinstance(obj, Rig) else Rig(obj, mesh)
