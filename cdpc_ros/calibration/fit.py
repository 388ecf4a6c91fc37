# Copyright 2026 cdpc_ros maintainers
# Licensed under the Apache License, Version 2.0.
"""The fit: the unknowns that explain still poses, by bounded robust nonlinear least squares.

Each pose is what the crane measured standing still: the winch angles the drives report, the
payload mass hung (known: a reference mass), the instrument's view of the marker (its frame),
and where present the cable tensions (the drives' torques). The model of a pose is the forward
geometrico-static model (cdpc_ros.model.forward: eqs. 7-9 and 20 with elastic cables, eq. 17) of
the candidate crane at the angles plus the winch offsets, seen through the instrument
(cdpc_ros.calibration.unknowns).

The residuals, each divided by its measurement's standard deviation (:class:`Noise`), are
minimised by scipy.optimize.least_squares (trust region reflective, a soft-L1 loss against
outliers, each unknown within 20 of its scales of the nominal). Before the fit the scaled
Jacobian's singular values say what the poses cannot separate: a combination known worse than its
scale is named and held at nominal, one parameter of it at a time (:data:`HOLD_ORDER`).
"""

from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from cdpc_ros.calibration.unknowns import pack, State, unknowns, unpack
from cdpc_ros.model.forward import forward_kinematics
from cdpc_ros.model.geometry import to_frame
from cdpc_ros.model.params import CraneParams

#: A combination of unknowns the poses pin to worse than its scale is not identifiable from them:
#: the fit keeps it near nominal by a prior of one scale on every unknown (a residual
#: (x - x_nominal) / scale each). One they pin to worse than 1 / NULL of its scale is a
#: degeneracy of the model (a gauge: moving it changes no measurement) and is held at nominal.
IDENTIFIABLE = 1.0
NULL = 1e3
#: Held always: a translation of the crane and the instrument together changes no measurement
#: (gravity is the same everywhere); the instrument's stated position fixes the base frame's
#: origin.
GAUGE = ('Tx', 'Ty')
#: Which unknown of an unidentifiable combination is held, first the ones a convention or
#: another measurement fixes.
HOLD_ORDER = ('B1x', 'B1y', 'My', 'Mx', 'h0', 'B3y', 'm', 'cy', 'cx', 'B3x', 'Hy',
              'Hx', 'Ta', 'dq1', 'dq2', 'dq3')
#: What would separate an unknown the poses cannot.
ADVICE = {
    'Tx': "the base frame's origin (the crane and the instrument moved together): fixed by the "
          "instrument's stated position",
    'h0': 'the hoist length measured once at homing (the hook below the platform)',
    'My': "the payload's reference point seen once by the instrument",
    'm': "the drives' torques (the cable tensions)",
    'cx': "the drives' torques (the cable tensions), or poses with other payload masses",
}
ADVICE['Ty'], ADVICE['Mx'], ADVICE['cy'] = ADVICE['Tx'], ADVICE['My'], ADVICE['cx']
ADVICE['B1x'] = ADVICE['B1y'] = ("the platform frame's origin P (every platform point moved "
                                 'together): fixed by B_1 as the drawing gives it; the platform '
                                 'seen by the instrument')
ADVICE['B3y'] = "the platform's pose seen by the instrument"
#: Held unknowns of these groups mean the poses are too few or too alike.
MUST_IDENTIFY = ('A3x', 'A3y', 'r_w1', 'r_w2', 'r_w3', 'r_h')
#: A pose whose residual (RMS, in standard deviations) exceeds this after a fit is an outlier.
OUTLIER = 5.0
#: Fewest poses for any fit.
MIN_POSES = 8


class CalibrationError(ValueError):
    """Data that cannot calibrate the crane (the message says why and what would)."""


@dataclass(frozen=True)
class Pose:
    """One still pose as measured (see the module docstring).

    Attributes
    ----------
    angles : ndarray, shape (3,)
        Winch angles as the drives report them (rad).
    payload_mass : float
        (kg)
    marker : ndarray, shape (2,)
        The marker in the instrument's frame (m).
    tensions : ndarray, shape (3,), or None
        Cable tensions (N).
    platform : ndarray, shape (3,), or None
        The platform as the instrument saw it, where it does: its reference point P in the
        instrument's frame (m) and its inclination less the instrument frame's angle (rad).
    samples : int
        The instrument's observations averaged into ``marker`` and ``platform``: their standard
        deviations are :class:`Noise`'s over its square root.
    """

    angles: np.ndarray
    payload_mass: float
    marker: np.ndarray
    tensions: np.ndarray | None = None
    platform: np.ndarray | None = None
    samples: int = 1


@dataclass(frozen=True)
class Noise:
    """Standard deviations of the measurements.

    One observation's of the marker's and the platform point's coordinates (m) and of the
    platform's inclination (rad); the tensions' of a pose (N).
    """

    marker: float = 0.0003
    tension: float = 0.5
    angle: float = 0.0015


class Model:
    """Residuals of a set of poses as a function of the free unknowns.

    ``nominal`` gives the parameters not estimated and the start; ``x0`` the starting vector
    (:func:`cdpc_ros.calibration.unknowns.pack`); ``free`` a boolean mask of the unknowns fitted.
    """

    def __init__(self, nominal, poses, x0, noise, free=None, prior=None):
        self.nominal, self.poses, self.noise = nominal, list(poses), noise
        self.x0 = np.asarray(x0, float)
        self.free = np.ones(len(self.x0), bool) if free is None else np.asarray(free, bool)
        #: scales of the free unknowns' prior (None: no prior residuals)
        self.prior = None if prior is None else np.asarray(prior, float)
        self._guess = [None] * len(self.poses)
        self.evaluations = 0

    def full(self, z):
        """Return the whole vector with the free unknowns ``z``."""
        x = self.x0.copy()
        x[self.free] = z
        return x

    def pose_residuals(self, x, keep_guess=True):
        """Return each pose's residual vector (in standard deviations) at the vector ``x``."""
        state = unpack(self.nominal, x)
        out = []
        for i, pose in enumerate(self.poses):
            fk = forward_kinematics(state.crane, np.asarray(pose.angles) + state.offsets,
                                    pose.payload_mass, guess=self._guess[i])
            if keep_guess:
                self._guess[i] = (fk.p[0], fk.p[1], fk.theta, fk.drum_angle)
            out.append(self._one(state, pose, fk))
        self.evaluations += 1
        return out

    def _one(self, state, pose, fk):
        n = self.noise
        each = np.sqrt(max(int(pose.samples), 1))
        seen = to_frame(state.instrument, fk.end_effector + np.asarray(state.marker))
        r = [(seen - pose.marker) * each / n.marker]
        if pose.tensions is not None:
            r.append((fk.tensions - pose.tensions) / n.tension)
        if pose.platform is not None:
            seen_p = to_frame(state.instrument, fk.p)
            r.append((seen_p - pose.platform[:2]) * each / n.marker)
            r.append([(fk.theta - state.instrument[2] - pose.platform[2]) * each / n.angle])
        return np.concatenate(r)

    def residuals(self, z):
        """Return every residual stacked, at the free unknowns ``z`` (then the prior's)."""
        prior = [] if self.prior is None else [(z - self.x0[self.free]) / self.prior]
        try:
            return np.concatenate(self.pose_residuals(self.full(z)) + prior)
        except ValueError:      # a step to a crane without equilibrium there: far from the data
            return np.concatenate([np.full(sum(self._sizes()), 1e4)] + prior)

    def _sizes(self):
        return [2 + (3 if p.tensions is not None else 0) + (3 if p.platform is not None else 0)
                for p in self.poses]

    def jacobian(self, z, scales, central=False):
        """Finite-difference Jacobian of :meth:`residuals` (columns of the free unknowns).

        Forward differences for the fit's steps; ``central`` ones (twice the evaluations) for
        the identifiability analysis, whose degeneracies are exact: a forward difference's
        curvature error (a hundredth of a scale's step) makes one look like a weak combination
        once the measurements are precise.
        """
        base = self.residuals(z)
        jac = np.empty((len(base), len(z)))
        for k in range(len(z)):
            step = 1e-2 * scales[k]
            ends = []
            for sign in ((1.0, -1.0) if central else (1.0,)):
                dz = z.copy()
                dz[k] += sign * step
                r = self.pose_residuals(self.full(dz), keep_guess=False)
                if self.prior is not None:
                    r.append((dz - self.x0[self.free]) / self.prior)
                ends.append(np.concatenate(r))
            jac[:, k] = (ends[0] - ends[1]) / (2 * step) if central else (ends[0] - base) / step
        return jac


@dataclass
class Calibration:
    """What a calibration found (see :func:`calibrate`)."""

    state: State
    x: np.ndarray
    std: np.ndarray                 # of each unknown, nan where held
    names: list
    held: list                      # (name, combination text, advice): degeneracies
    weak: list                      # (name, combination text, advice): kept near nominal
    condition: float                # of the scaled Jacobian of the free unknowns
    residuals_before: np.ndarray    # RMS per pose (standard deviations), at the start
    residuals_after: np.ndarray     # at the estimate (rejected poses included)
    rejected: list = field(default_factory=list)    # indices of outlier poses
    evaluations: int = 0


def _terms(v, names, cols):
    return ' '.join(f'{v[i]:+.2f} {names[cols[i]]}' for i in np.argsort(-np.abs(v))
                    if abs(v[i]) >= 0.1)


def identifiability(jac_scaled, names, free):
    """Hold unknowns until no combination of the free ones is a degeneracy; name the weak ones.

    Returns
    -------
    held : list of (name, combination text)
        Degeneracies (known to worse than :data:`NULL` scales), one unknown of each held.
    weak : list of (name, combination text)
        Combinations known to worse than one scale (:data:`IDENTIFIABLE`), by the unknown they
        move most: kept near nominal by the prior.
    free : ndarray of bool
    condition : float
        Largest over smallest singular value of the scaled Jacobian of what stays free.
    """
    free = np.array(free, bool)
    held = []
    for name in GAUGE:
        if name in names and free[names.index(name)]:
            free[names.index(name)] = False
            held.append((name, "the base frame's origin: the crane and the instrument moved "
                               'together'))
    while True:
        cols = np.flatnonzero(free)
        _, s, vt = np.linalg.svd(jac_scaled[:, cols], full_matrices=False)
        if s[-1] >= 1.0 / NULL:
            weak = [(names[cols[int(np.argmax(np.abs(vt[k])))]],
                     f'{_terms(vt[k], names, cols)} (known to {1.0 / s[k]:.3g} of its scales)')
                    for k in range(len(s)) if s[k] < IDENTIFIABLE]
            return held, weak, free, float(s[0] / s[-1])
        v = vt[-1]
        big = [cols[i] for i in np.flatnonzero(np.abs(v) >= 0.3 * np.abs(v).max())]
        order = {n: k for k, n in enumerate(HOLD_ORDER)}
        pick = min(big, key=lambda j: order.get(names[j], len(order)))
        held.append((names[pick], f'{_terms(v, names, cols)} (known to '
                                  f'{1.0 / max(s[-1], 1e-12):.3g} of its scales)'))
        free[pick] = False


def calibrate(nominal: CraneParams, poses, instrument=(0.0, 0.0, 0.0), marker=(0.0, 0.0),
              offsets=(0.0, 0.0, 0.0), noise: Noise = Noise(),
              max_nfev: int = 60) -> Calibration:
    """Fit the unknowns to still poses (see the module docstring).

    Parameters
    ----------
    nominal : CraneParams
        The crane file's crane: the start, and every parameter not estimated.
    poses : sequence of Pose
    instrument, marker : tuple
        The instrument's stated pose (x, y, angle) and marker offset: the start.
    offsets : tuple
        The winch offsets to start from (rad; zero: the drives file is right).
    noise : Noise
    max_nfev : int
        Most iterations of the fit.

    Raises
    ------
    CalibrationError
        Too few poses, a pose without an equilibrium for the nominal crane, a set of poses that
        cannot separate the geometry, or a fit that does not converge.
    """
    poses = list(poses)
    if len(poses) < MIN_POSES:
        raise CalibrationError(f'calibration needs at least {MIN_POSES} poses, got {len(poses)}')
    typical = np.mean([p.angles for p in poses], axis=0)
    names = [u.name for u in unknowns(nominal, typical)]
    scales = np.array([u.scale for u in unknowns(nominal, typical)])
    x0 = pack(nominal, offsets, instrument, marker)
    model = Model(nominal, poses, x0, noise)
    try:
        before = [float(np.sqrt(np.mean(r ** 2))) for r in model.pose_residuals(x0)]
    except ValueError as err:
        raise CalibrationError(f'a pose has no equilibrium on the nominal crane ({err}): is it '
                               'inside the static workspace?') from None
    jac = model.jacobian(x0, scales, central=True) * scales
    held, weak, free, condition = identifiability(jac, names, np.ones(len(names), bool))
    lost = [t for n, t in weak if n in MUST_IDENTIFY]
    if lost:
        raise CalibrationError(
            'the poses cannot separate ' + '; '.join(lost)
            + ': spread the poses over the workspace (heights, sides, payload masses)')
    rejected = []
    x = x0
    for _ in range(2):      # a fit, then one without the outliers it found
        use = [i for i in range(len(poses)) if i not in rejected]
        model = Model(nominal, [poses[i] for i in use], x0, noise, free, scales[free])
        s = scales[free]
        fit = least_squares(model.residuals, x0[free], jac=lambda z: model.jacobian(z, s),
                            x_scale=s, bounds=(x0[free] - 20 * s, x0[free] + 20 * s),
                            loss='soft_l1', f_scale=3.0, max_nfev=max_nfev, method='trf')
        if fit.status <= 0:
            raise CalibrationError(f'the fit did not converge: {fit.message}')
        x = model.full(fit.x)
        after = Model(nominal, poses, x, noise).pose_residuals(x)
        rms = np.array([float(np.sqrt(np.mean(r ** 2))) for r in after])
        new = [i for i in np.flatnonzero(rms > OUTLIER) if i not in rejected]
        if not new:
            break
        rejected += [int(i) for i in new]
        if len(poses) - len(rejected) < MIN_POSES:
            raise CalibrationError(f'{len(rejected)} of {len(poses)} poses are outliers '
                                   f'(residual over {OUTLIER} standard deviations)')
    j = fit.jac                         # residuals per unit of each free unknown
    dof = max(len(fit.fun) - len(fit.x), 1)
    sigma2 = max(float(np.sum(fit.fun ** 2)) / dof, 1.0)
    std = np.full(len(x), np.nan)
    std[free] = np.sqrt(np.diag(np.linalg.pinv(j.T @ j)) * sigma2)
    return Calibration(unpack(nominal, x), x, std, names,
                       [(n, t, ADVICE.get(n, 'poses spread further over the workspace'))
                        for n, t in held],
                       [(n, t, ADVICE.get(n, 'poses spread further over the workspace'))
                        for n, t in weak], condition, np.array(before), rms, rejected,
                       model.evaluations)


__all__ = ['calibrate', 'Calibration', 'CalibrationError', 'identifiability', 'Model', 'Noise',
           'Pose']
