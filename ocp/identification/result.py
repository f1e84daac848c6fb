"""The result of an identification: estimates, their uncertainty, the fit, the identified arm."""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

import flexmanip as fm
from flexmanip import _validate as _v

from . import paths as _paths

__all__ = ["IdentificationResult", "IdentifiabilityWarning"]

#: A Fisher information whose (scaled) condition number exceeds this cannot separate the parameters.
CONDITION_LIMIT = 1e10


class IdentifiabilityWarning(UserWarning):
    """The record cannot determine some of the estimated parameters (named in the message)."""


@dataclass(eq=False)
class IdentificationResult:
    """What :func:`ocp.identify` found.

    Attributes
    ----------
    estimates, standard_errors, initial : dict of str to float
        Estimated value, its standard error and the starting value, by path.
    params : flexmanip.ManipulatorParams
        The starting arm with the estimates written in (round-trips through ``to_toml``).
    paths : list of str
        The estimated paths, in the order of ``correlation``.
    correlation, covariance : numpy.ndarray
        Correlation and covariance of the estimates (Gauss-Newton covariance
        scaled by the residual variance); the covariance in the parameters'
        units.
    t : numpy.ndarray (n,)
        Sample times [s].
    output_names : list of str
        The fitted outputs.
    measured, fitted : numpy.ndarray (n, ny)
        The record and the identified model's response (the shooting
        trajectory at the solution, continuous to the integration accuracy).
    noise : dict of str to float
        The noise level of each output used as its weight (given, or estimated
        from its residual).
    statistics : dict
        ``rms`` (per output), ``cost`` (weighted sum of squares), ``sigma2``
        (residual variance factor; about 1 when the noise levels are right),
        ``dof``, ``n_values``, ``condition_number``, ``iterations``, ``wall_time``.
    success : bool
        True when the Gauss-Newton iteration converged.
    status, message : str
        How the fit ended.
    history : list of dict
        Per iteration: weighted cost, largest log-parameter step, damping.
    """

    estimates: dict[str, float]
    standard_errors: dict[str, float]
    initial: dict[str, float]
    params: fm.ManipulatorParams
    paths: list[str]
    correlation: np.ndarray
    covariance: np.ndarray
    t: np.ndarray
    output_names: list[str]
    measured: np.ndarray
    fitted: np.ndarray
    noise: dict[str, float]
    statistics: dict[str, Any]
    success: bool
    status: str
    message: str
    history: list[dict] = field(default_factory=list)

    # ------------------------------------------------------------------
    @classmethod
    def _from_fit(cls, params, paths, phi, r, J, fit, rec, s, trs, status, message, history, wall_time,
                 sigma_given: bool) -> "IdentificationResult":
        """Assemble the result from the last linearisation of the fit."""
        n_par = len(paths)
        rr, JJ = r.ravel(), J.reshape(-1, J.shape[2])
        keep = np.any(JJ != 0.0, axis=1) | (rr != 0.0)
        n_values, n_unknowns = int(keep.sum()), JJ.shape[1]
        dof = max(n_values - n_unknowns, 1)
        cost = float(rr @ rr)
        sigma2 = cost / dof
        scale = np.linalg.norm(JJ, axis=0)
        scale[scale == 0] = 1.0
        F = (JJ / scale).T @ (JJ / scale)
        w, V = np.linalg.eigh(F)
        cond = float(w[-1] / w[0]) if w[0] > 0 else np.inf
        Finv = (V / np.where(w > w[-1] * 1e-300, w, np.inf)) @ V.T
        cov_all = sigma2 * Finv / np.outer(scale, scale)
        cov_phi = cov_all[-n_par:, -n_par:]
        values = np.exp(phi)
        cov = cov_phi * np.outer(values, values)
        se = np.sqrt(np.maximum(np.diag(cov), 0.0))
        d = np.sqrt(np.maximum(np.diag(cov_phi), 1e-300))
        corr = cov_phi / np.outer(d, d)
        estimates = {p: float(v) for p, v in zip(paths, values)}
        x, a = fit.samples(trs, s, phi)
        fitted = fit.arm.outputs(x, a, phi)
        resid = rec.y - fitted
        rms = {n: float(np.sqrt(np.mean(resid[1:, k] ** 2))) for k, n in enumerate(rec.names)}
        res = cls(
            estimates=estimates,
            standard_errors={p: float(e) for p, e in zip(paths, se)},
            initial={p: _paths.get_value(params, p) for p in paths},
            params=_paths.with_values(params, estimates),
            paths=list(paths), correlation=corr, covariance=cov, t=rec.t.copy(),
            output_names=list(rec.names), measured=rec.y.copy(), fitted=fitted,
            noise={n: float(sg) for n, sg in zip(rec.names, fit.sigma)},
            statistics={"rms": rms, "cost": cost, "sigma2": sigma2, "dof": dof, "n_values": n_values,
                        "condition_number": cond, "iterations": len(history), "wall_time": wall_time,
                        "noise_estimated": not sigma_given},
            success=status == "success", status=status, message=message, history=history,
        )
        res._warn_unidentifiable(w, V, scale)
        return res

    def _warn_unidentifiable(self, w, V, scale) -> None:
        rel = {p: self.standard_errors[p] / abs(self.estimates[p]) for p in self.paths}
        weak = [p for p in self.paths if not rel[p] < 1.0]
        n_par = len(self.paths)
        if self.statistics["condition_number"] > CONDITION_LIMIT:
            vec = V[-n_par:, 0]
            weak += [p for p, c in zip(self.paths, vec) if abs(c) > 0.3 and p not in weak]
        if weak:
            self.statistics["unidentifiable"] = weak
            warnings.warn(
                f"identify: the record cannot determine {weak} (relative standard errors "
                f"{', '.join(f'{p}: {rel[p]:.3g}' for p in weak)}; Fisher-information condition number "
                f"{self.statistics['condition_number']:.3g}). Excite the arm differently, measure more "
                f"outputs, or fix these parameters.", IdentifiabilityWarning, stacklevel=4)

    # ------------------------------------------------------------------
    @property
    def residuals(self) -> dict[str, np.ndarray]:
        """Measured minus fitted, per output."""
        return {n: self.measured[:, k] - self.fitted[:, k] for k, n in enumerate(self.output_names)}

    @property
    def relative_standard_errors(self) -> dict[str, float]:
        """Standard error over estimate, per path."""
        return {p: self.standard_errors[p] / abs(self.estimates[p]) for p in self.paths}

    def summary(self) -> str:
        """A table of the estimates, their standard errors and the starting values."""
        lines = [f"identification: {self.message} ({self.statistics['wall_time']:.1f} s)",
                 f"{'parameter':<24}{'estimate':>14}{'std. error':>14}{'rel.':>9}{'start':>14}"]
        for p in self.paths:
            lines.append(f"{p:<24}{self.estimates[p]:>14.6g}{self.standard_errors[p]:>14.3g}"
                         f"{self.relative_standard_errors[p]:>9.2%}{self.initial[p]:>14.6g}")
        lines.append("rms residual: " + ", ".join(f"{n} {v:.3g}" for n, v in self.statistics["rms"].items()))
        return "\n".join(lines)

    def to_pandas(self) -> "Any":
        """The fit as a DataFrame: per output the measured column, ``<name>_fit`` and ``<name>_residual``; index ``t``."""
        from flexmanip._optional import require_pandas

        pd = require_pandas("IdentificationResult.to_pandas()")
        data = {}
        for k, n in enumerate(self.output_names):
            data[n] = self.measured[:, k]
            data[f"{n}_fit"] = self.fitted[:, k]
            data[f"{n}_residual"] = self.measured[:, k] - self.fitted[:, k]
        return pd.DataFrame(data, index=pd.Index(self.t, name="t"))

    def parameters(self) -> "Any":
        """The estimates as a DataFrame: ``estimate``, ``standard_error``, ``relative_error``, ``initial``."""
        from flexmanip._optional import require_pandas

        pd = require_pandas("IdentificationResult.parameters()")
        return pd.DataFrame({"estimate": self.estimates, "standard_error": self.standard_errors,
                             "relative_error": self.relative_standard_errors, "initial": self.initial},
                            index=pd.Index(self.paths, name="path"))

    def plot(self, outputs: Sequence[str] | None = None, *, ax: Any = None, fig: Any = None) -> Any:
        """Measured against fitted, one panel per output (residual on a second axis, faint).

        Parameters
        ----------
        outputs : sequence of str, optional
            Which outputs (default: all fitted).
        ax : matplotlib Axes or sequence of Axes, optional
            One per panel (:func:`flexmanip.plot_axes.panels`).
        fig : matplotlib Figure, optional
            A figure to draw new panels into.

        Returns
        -------
        matplotlib Axes or numpy.ndarray of Axes
        """
        from flexmanip.plot_axes import panels, returned

        names = list(self.output_names) if outputs is None else list(outputs)
        for n in names:
            if n not in self.output_names:
                raise ValueError(f"outputs: {n!r} was not fitted; fitted: {self.output_names}")
        _, axes = panels(len(names), ax=ax, fig=fig)
        for a, n in zip(axes, names):
            k = self.output_names.index(n)
            a.plot(self.t, self.measured[:, k], ".", ms=2, color="0.5", label="measured")
            a.plot(self.t, self.fitted[:, k], "-", lw=1.2, color="C0", label="fitted")
            a.plot(self.t, self.measured[:, k] - self.fitted[:, k], "-", lw=0.6, color="C3", alpha=0.7,
                   label="residual")
            a.set_ylabel(n)
            a.legend(loc="upper right", fontsize="small")
        axes[-1].set_xlabel("t [s]")
        return returned(axes)
