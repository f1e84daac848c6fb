"""Identification from natural frequencies: a tap test's modes, and parameters fitted to them.

Many labs start here: tap the arm, record its free vibration, read the
natural frequencies and damping ratios, and fit the stiffnesses to them.

* :func:`free_response_modes` finds the modes of a measured free response:
  peaks of the windowed spectrum (peak picking), then a nonlinear
  least-squares fit of a sum of exponentially decaying sinusoids to the
  record, which refines each frequency and gives its damping ratio.
* :func:`fit_frequencies` fits parameters to measured frequencies: the
  undamped modes of the arm linearised at rest, ``K v = omega^2 M v`` (the
  same linearisation as :func:`flexmanip.natural_frequencies`), with ``M`` and
  ``K`` built once with the estimated fields as CasADi symbols, so each
  evaluation is one small generalised eigenproblem; least squares on the
  relative frequency errors in the log-parameters (SciPy's trust region).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

import casadi as ca
import numpy as np
import scipy.linalg as sla
from scipy.optimize import least_squares

import flexmanip as fm
from flexmanip import _validate as _v
from flexmanip.model import lagrange_equations

from . import paths as _paths

__all__ = ["ModalEstimate", "free_response_modes", "FrequencyFit", "fit_frequencies", "modal_frequencies"]


@dataclass
class ModalEstimate:
    """Modes found in a free response.

    Attributes
    ----------
    frequencies : numpy.ndarray
        Undamped natural frequencies [rad/s], ascending.
    damping_ratios : numpy.ndarray
        Damping ratio of each mode.
    amplitudes : numpy.ndarray
        Initial amplitude of each mode in the signal.
    rms_residual : float
        RMS of the signal minus the fitted sum of decaying sinusoids.
    """

    frequencies: np.ndarray
    damping_ratios: np.ndarray
    amplitudes: np.ndarray
    rms_residual: float

    @property
    def frequencies_hz(self) -> np.ndarray:
        """The frequencies in Hz."""
        return self.frequencies / (2 * np.pi)

    def to_pandas(self) -> Any:
        """The modes as a DataFrame: ``frequency_hz``, ``damping_ratio``, ``amplitude``; index ``mode``."""
        from flexmanip._optional import require_pandas

        pd = require_pandas("ModalEstimate.to_pandas()")
        return pd.DataFrame({"frequency_hz": self.frequencies_hz, "damping_ratio": self.damping_ratios,
                             "amplitude": self.amplitudes},
                            index=pd.Index(np.arange(1, self.frequencies.size + 1), name="mode"))

    def plot(self, *, ax: Any = None, fig: Any = None) -> Any:
        """Each mode's amplitude at its frequency, labelled with its damping ratio.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (:func:`flexmanip.plot_axes.panels`).
        fig : matplotlib Figure, optional
            A figure to draw into.

        Returns
        -------
        matplotlib Axes
        """
        from flexmanip.plot_axes import panels, returned

        _, axes = panels(1, ax=ax, fig=fig)
        a = axes[0]
        a.stem(self.frequencies_hz, self.amplitudes)
        for f, amp, z in zip(self.frequencies_hz, self.amplitudes, self.damping_ratios):
            a.annotate(f"ζ = {z:.2g}", (f, amp), textcoords="offset points", xytext=(4, 4), fontsize="small")
        a.set_xlabel("frequency [Hz]")
        a.set_ylabel("amplitude")
        return returned(axes)


def free_response_modes(t: Any, y: Any, n_modes: int = 2, *, f_min: float | None = None,
                        f_max: float | None = None) -> ModalEstimate:
    """Natural frequencies and damping ratios of a measured free response.

    Parameters
    ----------
    t : array_like (n,)
        Uniform sample times [s].
    y : array_like (n,)
        The free response (e.g. a tip strain gauge after a tap), no torque applied.
    n_modes : int
        How many modes to find (the largest spectral peaks in the band).
    f_min, f_max : float, optional
        Band searched [Hz]; default from two frequency bins to 0.9 of Nyquist.

    Returns
    -------
    ModalEstimate

    Raises
    ------
    ValueError
        If the record is too short, has NaN, or holds fewer peaks than ``n_modes``.
    """
    t = _v.times("t", t, min_size=16)
    y = _v.real_array("y", y, (t.size,), shape_text=f"({t.size},) (one value per time)")
    n_modes = _v.integer("n_modes", n_modes, low=1)
    dt = t[1] - t[0]
    if np.abs(np.diff(t) - dt).max() > 1e-6 * dt:
        raise ValueError("t must be uniformly sampled for a spectrum")
    n = t.size
    nfft = 8 * int(2 ** math.ceil(math.log2(n)))
    spec = np.abs(np.fft.rfft((y - y.mean()) * np.hanning(n), nfft))
    freq = np.fft.rfftfreq(nfft, dt)
    lo = 2.0 / (n * dt) if f_min is None else _v.positive("f_min", f_min)
    hi = 0.45 / dt if f_max is None else _v.positive("f_max", f_max)
    band = (freq >= lo) & (freq <= hi)
    peaks = [k for k in range(1, spec.size - 1) if band[k] and spec[k] >= spec[k - 1] and spec[k] > spec[k + 1]]
    if len(peaks) < n_modes:
        raise ValueError(f"free_response_modes: found {len(peaks)} spectral peak(s) in {lo:.3g}..{hi:.3g} Hz, "
                         f"{n_modes} asked; record longer or pass fewer n_modes")
    # the largest peaks, separated by at least four bins of the unpadded spectrum
    order = sorted(peaks, key=lambda k: -spec[k])
    chosen: list[int] = []
    for k in order:
        if all(abs(freq[k] - freq[c]) > 4.0 / (n * dt) for c in chosen):
            chosen.append(k)
        if len(chosen) == n_modes:
            break
    f0 = np.sort(freq[chosen])
    tt = t - t[0]

    def model(z):
        out = np.full(n, z[-1])
        for k in range(len(f0)):
            w, zeta, A, B = z[4 * k: 4 * k + 4]
            wd = w * math.sqrt(max(1 - zeta ** 2, 1e-12))
            out += np.exp(-zeta * w * tt) * (A * np.cos(wd * tt) + B * np.sin(wd * tt))
        return out

    z0 = []
    for f in f0:
        z0 += [2 * np.pi * f, 0.01, 0.0, 0.0]
    z0 = np.array(z0 + [float(y.mean())])
    # amplitudes first (linear least squares at the peak frequencies), then everything together
    basis = [np.ones(n)]
    for f in f0:
        basis += [np.cos(2 * np.pi * f * tt), np.sin(2 * np.pi * f * tt)]
    coef = np.linalg.lstsq(np.column_stack(basis), y, rcond=None)[0]
    for k in range(len(f0)):
        z0[4 * k + 2: 4 * k + 4] = coef[1 + 2 * k: 3 + 2 * k]
    z0[-1] = coef[0]
    lower = np.concatenate([[0.5 * 2 * np.pi * f, 0.0, -np.inf, -np.inf] for f in f0] + [[-np.inf]])
    upper = np.concatenate([[1.5 * 2 * np.pi * f, 0.99, np.inf, np.inf] for f in f0] + [[np.inf]])
    sol = least_squares(lambda z: model(z) - y, z0, bounds=(lower, upper), x_scale="jac")
    z = sol.x
    w = z[0::4][:len(f0)]
    zeta = z[1::4][:len(f0)]
    amp = np.hypot(z[2::4][:len(f0)], z[3::4][:len(f0)])
    order = np.argsort(w)
    return ModalEstimate(w[order], zeta[order], amp[order], float(np.sqrt(np.mean(sol.fun ** 2))))


class _ModalModel:
    """``M`` and ``K`` of the arm at rest as functions of the log-parameters."""

    def __init__(self, params: fm.ManipulatorParams, paths: Sequence[str], lock_motors: bool) -> None:
        model = fm.FlexibleManipulator(params, compile=False)
        if params.gravity != 0.0:
            raise ValueError("fit_frequencies: the arm must be in a horizontal plane (gravity = 0): the "
                             "modes about a sagging equilibrium depend on the parameters through it")
        q, v = ca.SX.sym("q", model.nq), ca.SX.sym("v", model.nq)
        u = ca.SX.sym("u", model.nu)
        phi = _paths.symbols(paths)
        view = _paths.symbolic_view(params, {p: ca.exp(phi[k]) for k, p in enumerate(paths)})
        T, V, Q, _ = model.energies(q, v, view)
        M, f = lagrange_equations(q, v, u, T, V, Q, model.input_matrix)
        K = -ca.jacobian(f, q)
        zero = [np.zeros(model.nq), np.zeros(model.nq), np.zeros(model.nu)]
        self._f = ca.Function("mk", [q, v, u, phi], [M, K])
        self._zero = zero
        keep = [k for k in range(model.nq) if not (lock_motors and k in model.theta_indices)]
        self.keep = keep
        self.n_rigid = 0 if lock_motors else model.nu

    def frequencies(self, phi: np.ndarray) -> np.ndarray:
        M, K = (np.asarray(a) for a in self._f(*self._zero, phi))
        k = np.ix_(self.keep, self.keep)
        lam = sla.eigh(0.5 * (K[k] + K[k].T), 0.5 * (M[k] + M[k].T), eigvals_only=True)
        return np.sqrt(np.maximum(lam[self.n_rigid:], 0.0))


def modal_frequencies(params: fm.ManipulatorParams, lock_motors: bool = False) -> np.ndarray:
    """Undamped natural frequencies [rad/s] of the arm at rest (the linearisation :func:`fit_frequencies` fits).

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The arm (horizontal plane).
    lock_motors : bool
        Hold every shaft angle.

    Returns
    -------
    numpy.ndarray
        Ascending, the rigid-body (zero) modes excluded.
    """
    mm = _ModalModel(params, ["payload.mass"] if params.payload.mass > 0 else [], lock_motors)
    return mm.frequencies(np.log([params.payload.mass]) if params.payload.mass > 0 else np.zeros(0))


@dataclass
class FrequencyFit:
    """Parameters fitted to measured natural frequencies.

    Attributes
    ----------
    estimates : dict of str to float
        The fitted values, by path.
    params : flexmanip.ManipulatorParams
        The arm with the estimates written in.
    measured, fitted : numpy.ndarray
        Measured and fitted frequencies [rad/s] of the matched modes.
    modes : list of int
        Which modes (0 = lowest flexible mode) were matched.
    relative_errors : numpy.ndarray
        ``fitted / measured - 1``.
    success : bool
    message : str
    """

    estimates: dict[str, float]
    params: fm.ManipulatorParams
    measured: np.ndarray
    fitted: np.ndarray
    modes: list[int]
    relative_errors: np.ndarray
    success: bool
    message: str

    def to_pandas(self) -> Any:
        """Measured and fitted frequencies [Hz] and their relative error; index ``mode`` (0 = lowest)."""
        from flexmanip._optional import require_pandas

        pd = require_pandas("FrequencyFit.to_pandas()")
        return pd.DataFrame({"measured_hz": self.measured / (2 * np.pi), "fitted_hz": self.fitted / (2 * np.pi),
                             "relative_error": self.relative_errors}, index=pd.Index(self.modes, name="mode"))

    def plot(self, *, ax: Any = None, fig: Any = None) -> Any:
        """Fitted against measured frequency per mode.

        Parameters
        ----------
        ax : matplotlib Axes, optional
            Where to draw (:func:`flexmanip.plot_axes.panels`).
        fig : matplotlib Figure, optional
            A figure to draw into.

        Returns
        -------
        matplotlib Axes
        """
        from flexmanip.plot_axes import panels, returned

        _, axes = panels(1, ax=ax, fig=fig)
        a = axes[0]
        a.plot(self.modes, self.measured / (2 * np.pi), "o", label="measured")
        a.plot(self.modes, self.fitted / (2 * np.pi), "x", label="fitted")
        a.set_xlabel("mode")
        a.set_ylabel("frequency [Hz]")
        a.legend()
        return returned(axes)


def fit_frequencies(params: fm.ManipulatorParams, frequencies: Any, estimate: Sequence[str], *,
                    modes: Sequence[int] | None = None, lock_motors: bool = False) -> FrequencyFit:
    """Fit parameters so that the arm's natural frequencies match measured ones.

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The starting arm (horizontal plane); the fields not estimated are known.
    frequencies : array_like
        Measured natural frequencies [rad/s] (e.g. ``free_response_modes(...).frequencies``).
    estimate : sequence of str
        Parameter paths (at most as many as frequencies), e.g. ``["links[0].EI", "links[1].EI"]``.
    modes : sequence of int, optional
        Which of the arm's flexible modes (0 = lowest) each frequency is;
        default the lowest ``len(frequencies)``.
    lock_motors : bool
        The test held the shaft angles (motors locked); default free shafts.

    Returns
    -------
    FrequencyFit

    Raises
    ------
    ValueError
        More parameters than frequencies, a bad path, or frequencies not positive.
    """
    paths = _paths.check_paths(params, estimate)
    meas = _v.real_array("frequencies", frequencies, (None,), low=0.0, low_inclusive=False)
    if meas.size < len(paths):
        raise ValueError(f"fit_frequencies: {len(paths)} parameters cannot be fitted to {meas.size} "
                         f"frequencies; measure more modes or estimate fewer parameters")
    lock_motors = _v.boolean("lock_motors", lock_motors)
    mm = _ModalModel(params, paths, lock_motors)
    n_avail = len(mm.keep) - mm.n_rigid
    if modes is None:
        modes = list(range(meas.size))
    modes = [_v.integer("modes[i]", m, low=0, high=n_avail - 1) for m in modes]
    if len(modes) != meas.size:
        raise ValueError(f"modes must name one mode per frequency ({meas.size}), got {len(modes)}")
    phi0 = np.log([_paths.get_value(params, p) for p in paths])
    sol = least_squares(lambda ph: mm.frequencies(ph)[modes] / meas - 1.0, phi0, x_scale=1.0,
                        xtol=1e-12, ftol=1e-14, gtol=1e-14)
    est = {p: float(np.exp(v)) for p, v in zip(paths, sol.x)}
    fitted = mm.frequencies(sol.x)[modes]
    return FrequencyFit(est, _paths.with_values(params, est), meas, fitted, modes, fitted / meas - 1.0,
                        bool(sol.success), str(sol.message))
