"""An experiment to identify from: a multisine excitation and the Fisher information it gives.

A parameter is identifiable from a record when the outputs' sensitivities to
it are large against the noise and not parallel to the others'.  The Fisher
information ``F = J' W J`` (``J`` the sensitivities of the weighted outputs to
the log-parameters, computed exactly along the nominal response,
:mod:`.shooting`) measures both: ``sqrt(diag(F^-1))`` are the relative standard
errors a fit of that record would reach, its condition number how well the
parameters separate.  :func:`multisine` gives a Schroeder-phased multisine per
joint (low crest factor, so most of the torque limit goes into excitation),
within the torque limits; :func:`fisher_information` rates any excitation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from . import paths as _paths
from .shooting import ParametricArm

__all__ = ["multisine", "fisher_information", "FisherInformation"]


def multisine(duration: float, torque_limit: Any, *, sample_rate: float = 1000.0,
              frequencies: Any = None, n_joints: int | None = None, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A Schroeder-phased multisine torque per joint, within the torque limits.

    Parameters
    ----------
    duration : float
        Length of the experiment [s].
    torque_limit : float or array_like (N,)
        Largest torque per joint [N m]; the signal's peak equals it.
    sample_rate : float
        Samples per second [Hz] (the torque is held between samples).
    frequencies : array_like, optional
        Excited frequencies [Hz]; default the harmonics of ``1/duration``
        from 1 to 20 Hz (below the paper arm's first mode: large quasi-static
        deflections; include the modes' frequencies to excite them directly).
    n_joints : int, optional
        Number of joints (default the size of ``torque_limit``, else 1).
    seed : int
        Offsets the Schroeder phases between joints (different but reproducible signals).

    Returns
    -------
    (numpy.ndarray (n,), numpy.ndarray (n, N))
        Times [s] and torques [N m], starting and ending at zero torque.
    """
    duration = _v.positive("duration", duration)
    sample_rate = _v.positive("sample_rate", sample_rate)
    lim = np.atleast_1d(_v.real_array("torque_limit", torque_limit, [(), (None,)], low=0.0, low_inclusive=False))
    N = lim.size if n_joints is None else _v.integer("n_joints", n_joints, low=1)
    lim = np.broadcast_to(lim, (N,)) if lim.size in (1, N) else None
    if lim is None:
        raise ValueError("torque_limit must be one value or one per joint")
    if frequencies is None:
        f0 = 1.0 / duration
        freqs = f0 * np.arange(max(1, math.ceil(1.0 / f0)), math.floor(20.0 / f0) + 1)
    else:
        freqs = _v.real_array("frequencies", frequencies, (None,), low=0.0, low_inclusive=False)
    if freqs.max() >= 0.5 * sample_rate:
        raise ValueError(f"frequencies must stay below the Nyquist frequency {0.5 * sample_rate:g} Hz")
    t = np.arange(0.0, duration + 0.5 / sample_rate, 1.0 / sample_rate)
    window = np.sin(np.pi * t / t[-1]) ** 2            # starts and ends at rest
    K = freqs.size
    u = np.empty((t.size, N))
    for j in range(N):
        k = np.arange(1, K + 1)
        phase = -np.pi * k * (k - 1) / K + 2 * np.pi * (j + seed) / (N + 1)
        sig = (window[:, None] * np.cos(2 * np.pi * freqs[None, :] * t[:, None] + phase[None, :])).sum(axis=1)
        u[:, j] = lim[j] * sig / np.abs(sig).max()
    return t, u


@dataclass
class FisherInformation:
    """How well a record would determine the parameters.

    Attributes
    ----------
    paths : list of str
        The parameters, in the order of ``matrix``.
    matrix : numpy.ndarray
        Fisher information of the log-parameters (dimensionless).
    relative_standard_errors : dict of str to float
        ``sqrt(diag(F^-1))``: the standard error a fit would reach, over the value.
    condition_number : float
        Of ``F`` scaled to unit diagonal (large: parameters that the record cannot tell apart).
    """

    paths: list[str]
    matrix: np.ndarray
    relative_standard_errors: dict[str, float]
    condition_number: float

    def to_pandas(self) -> Any:
        """The predicted relative standard errors; index ``path``."""
        from flexmanip._optional import require_pandas

        pd = require_pandas("FisherInformation.to_pandas()")
        return pd.DataFrame({"relative_standard_error": self.relative_standard_errors},
                            index=pd.Index(self.paths, name="path"))

    def plot(self, *, ax: Any = None, fig: Any = None) -> Any:
        """The predicted relative standard errors, one bar per parameter (log scale).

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
        a.bar(self.paths, [self.relative_standard_errors[p] for p in self.paths])
        a.set_yscale("log")
        a.set_ylabel("relative standard error")
        a.tick_params(axis="x", labelrotation=30)
        return returned(axes)


def fisher_information(params: fm.ManipulatorParams, t: Any, torque: Any, estimate: Sequence[str], *,
                       noise: Mapping[str, float], hold: str = "constant",
                       max_step: float = 1e-3) -> FisherInformation:
    """The Fisher information of an experiment: torque ``torque`` on the grid ``t``, from rest.

    Parameters
    ----------
    params : flexmanip.ManipulatorParams
        The nominal arm.
    t : array_like (n,)
        Uniform sample times [s].
    torque : array_like (n, N)
        Torques at the samples [N m].
    estimate : sequence of str
        Parameter paths.
    noise : dict of str to float
        Output name -> noise standard deviation; the measured outputs, e.g.
        ``{"theta1": 1e-5, "tip_deflection_1": 1e-6}``.
    hold : {"constant", "linear"}
        Torque between samples.
    max_step : float
        Largest integration step [s].

    Returns
    -------
    FisherInformation
    """
    paths = _paths.check_paths(params, estimate)
    tt = _v.times("t", t, min_size=3)
    model = fm.FlexibleManipulator(params, compile=False)
    u = _v.real_array("torque", torque, (tt.size, model.nu), shape_text=f"({tt.size}, {model.nu})")
    if not isinstance(noise, Mapping) or not noise:
        raise TypeError("noise must be a dict output name -> noise standard deviation")
    names = list(noise)
    sigma = np.array([_v.positive(f"noise[{n!r}]", noise[n]) for n in names])
    arm = ParametricArm(params, paths, names, work=(tt.size - 1) * max(1, math.ceil((tt[1] - tt[0]) / max_step - 1e-9)))
    phi = np.log([_paths.get_value(params, p) for p in paths])
    x0, dx0, _ = arm.rest_state(np.zeros(model.nu), u[0], phi)
    dt = tt[1] - tt[0]
    tr = arm.integrate(tt, u, x0, phi, max(1, math.ceil(dt / max_step - 1e-9)), hold=hold)
    if not tr.ok:
        raise ValueError(f"the experiment does not simulate: {tr.message}")
    y, yx, ya, yp = arm.outputs(tr.x, tr.a, phi, jac=True)
    nx = arm.nx
    S = tr.dx[:, :, nx:] + np.einsum("kxz,zp->kxp", tr.dx[:, :, :nx], dx0)
    Sa = tr.da[:, :, nx:] + np.einsum("kaz,zp->kap", tr.da[:, :, :nx], dx0)
    J = np.einsum("kyx,kxp->kyp", yx, S) + np.einsum("kya,kap->kyp", ya, Sa) + yp
    J[0, [n.startswith("tip_acceleration_") for n in names]] = 0.0
    J /= sigma[None, :, None]
    JJ = J.reshape(-1, len(paths))
    F = JJ.T @ JJ
    d = np.sqrt(np.diag(F))
    Fs = F / np.outer(d, d)
    w = np.linalg.eigvalsh(Fs)
    cond = float(w[-1] / w[0]) if w[0] > 0 else math.inf
    cov = np.linalg.pinv(F)
    rse = {p: float(math.sqrt(max(cov[k, k], 0.0))) for k, p in enumerate(paths)}
    return FisherInformation(list(paths), F, rse, cond)
