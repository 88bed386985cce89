"""What Newton's method in statics and dynamics shares: the test for the round-off floor.

A residual cannot be driven below the round-off of its own evaluation.  Estimating that
floor from the terms of the sum (the ``noise`` of the element kernels) is a good guide,
but only an estimate: on a stiff shell at tiny strains the actual floor was found 13
times above ten times the estimate, and a tolerance tied to the estimate alone then
never holds.  The test here holds by construction instead: when Newton's last
correction moved no coordinate by more than :data:`FLOOR_ULPS` units in the last place
of the coordinates, and the residual did not fall by half with it, another iteration
can change nothing but the round-off.  The iterate is then as converged as the
arithmetic allows, and the caller says so.
"""
import numpy as np

#: a correction within this many units in the last place of the coordinates is round-off
#: (1e3: the floor of the Scordelis-Lo roof at 1e-3 of its load is reached with
#: corrections of 1-3 ulps of its 25 m coordinates; quadratic convergence from a
#: correction of 1e3 ulps would reach 1e-26 of the coordinates in one more iteration)
FLOOR_ULPS = 1e3
EPS = float(np.finfo(float).eps)


def correction_size(full, size):
    """Largest nodal correction [m] of a (nn, 5) Newton correction: translations, and
    director rotations [rad] times the model size ``size`` [m]."""
    if full.size == 0:
        return 0.0
    return float(max(np.abs(full[:, :3]).max(), size * np.abs(full[:, 3:]).max()))


def at_round_off_floor(residuals, correction, coordinates):
    """True if the iteration has stalled at the round-off floor.

    Parameters
    ----------
    residuals : sequence of float
        Residual norms, the current one last.
    correction : float
        Size of the correction that led to the current iterate [m]
        (:func:`correction_size`).
    coordinates : float
        Magnitude of the coordinates [m] (the largest |X| and the model size): their
        unit in the last place sets what a correction can still change.
    """
    return (len(residuals) >= 2 and residuals[-1] > 0.5 * residuals[-2]
            and correction <= FLOOR_ULPS * EPS * coordinates)


def floor_note(rn, scale, correction):
    """The words a result gives for an iterate accepted at the round-off floor."""
    return (f"converged at the round-off floor: residual {rn:.3e} ({rn / max(scale, 1e-300):.1e} of the force "
            f"scale), last correction {correction:.1e} m")
