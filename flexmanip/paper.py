"""The simulation study of Nahvi & Ahmadi, reproduced.

The paper applies "torque profiles in the form of sine functions with
different amplitudes" to the Table 1 arm (two elements per link), without and
with the payload, but gives neither the profiles nor the plane of motion.
This module fixes them (stated again in ``findings.md``, which the study
writes, and in ``notebooks/01_paper_reproduction.ipynb``):

* torques ``tau_i(t) = A_i sin(2 pi f t)``, ``f = 1 Hz``, from rest, 2 s;
* ``equal``: ``A_1 = A_2 = 0.5 N m``; ``ratio2``: ``A_1 = 1, A_2 = 0.5 N m``;
* ``payload``: ``ratio2`` with the paper's payload and both amplitudes
  doubled (the arm's inertia about joint 1 grows by 1.97x);
* ``ratio2_rigid_joints``: ``ratio2`` with rigid joints, the reference for
  the effect of joint flexibility;
* the arm hanging in a vertical plane (see :func:`case_params` for why).

:func:`check_findings` checks the paper's findings on the simulations and
says what was measured; :func:`run_paper` runs the cases in worker processes
and writes every figure of a case from one drawing.
"""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable, Mapping

import numpy as np

from . import _validate as _v
from .model import FlexibleManipulator
from .params import ManipulatorParams

__all__ = [
    "CONFIGURATIONS",
    "TORQUE_FREQUENCY",
    "DURATION",
    "PaperCase",
    "Finding",
    "PaperStudy",
    "paper_cases",
    "case_params",
    "initial_state",
    "run_case",
    "joint_mode_bracket",
    "elastic_frequencies",
    "dominant_frequency",
    "swing_sense",
    "check_findings",
    "findings_table",
    "write_case_outputs",
    "write_findings_figures",
    "plot_joint_flexibility",
    "plot_payload_effect",
    "run_paper",
]

#: Torque frequency of every case [Hz].
TORQUE_FREQUENCY = 1.0
#: Default simulated duration [s] (two torque periods).
DURATION = 2.0
#: Output step of the study [s]: resolves the joint modes (~460-530 Hz).
OUTPUT_STEP = 5e-4

#: Planes of motion / starting states: name -> (gravity [m/s^2], initial shaft angles [rad]).
CONFIGURATIONS: dict[str, tuple[float, tuple[float, float]]] = {
    "hanging": (9.81, (-math.pi / 2, 0.0)),
    "horizontal-plane": (0.0, (0.0, 0.0)),
    "horizontal-release": (9.81, (0.0, 0.0)),
}


@dataclass(frozen=True)
class PaperCase:
    """One run of the study: sine torques on the Table 1 arm.

    Parameters
    ----------
    name : str
        Short identifier (also the output sub-directory).
    title : str
        Human-readable description for figure titles (matplotlib mathtext).
    amplitude : tuple of float
        Torque amplitudes ``A_i`` [N m], one per joint.
    frequency : float
        Torque frequency ``f`` [Hz]; ``tau_i = A_i sin(2 pi f t)``.
    payload : bool
        With the paper's payload at the tip of link 2.
    rigid_joints : bool
        Rigid joints (no torsional coordinates) instead of ``k_t = 33000``.
    """

    name: str
    title: str
    amplitude: tuple[float, ...]
    frequency: float = TORQUE_FREQUENCY
    payload: bool = False
    rigid_joints: bool = False

    def torque(self) -> Any:
        """The torque profile, a :class:`flexmanip.profiles.Sine`."""
        from .profiles import Sine

        return Sine(amplitude=np.array(self.amplitude, dtype=float), frequency=self.frequency)

    def describe(self) -> str:
        """``tau_1 = 1 sin(2 pi 1 t) N m, ...`` with the arm variant."""
        parts = [f"tau_{i + 1} = {a:g} sin(2 pi {self.frequency:g} t) N m" for i, a in enumerate(self.amplitude)]
        arm = ("with payload" if self.payload else "no payload") + (", rigid joints" if self.rigid_joints else "")
        return ", ".join(parts) + f" ({arm})"

    def label(self) -> str:
        """The torques and the arm variant in mathtext, for figure titles."""
        f = r"\," if self.frequency == 1 else rf"\cdot{self.frequency:g}\,"     # t in s, f in Hz
        parts = [rf"$\tau_{i + 1} = {a:g}\,\sin(2\pi{f}t)$ N m" for i, a in enumerate(self.amplitude)]
        arm = ("with payload" if self.payload else "no payload") + (", rigid joints" if self.rigid_joints else "")
        return ", ".join(parts) + f" ({arm})"


def paper_cases(amplitude: float = 0.5, payload_factor: float = 2.0,
                frequency: float = TORQUE_FREQUENCY) -> dict[str, PaperCase]:
    """The cases of the study, by name.

    Parameters
    ----------
    amplitude : float
        Base amplitude ``A_2`` [N m] of the cases without payload; > 0.
    payload_factor : float
        Factor on both amplitudes in the payload case; > 0.
    frequency : float
        Torque frequency [Hz]; > 0.
    """
    a = _v.positive("amplitude", amplitude)
    k = _v.positive("payload_factor", payload_factor)
    frequency = _v.positive("frequency", frequency)
    cases = [
        PaperCase("equal", r"equal amplitudes, $\tau_1 = \tau_2$", (a, a), frequency),
        PaperCase("ratio2", r"$\tau_1 = 2\,\tau_2$", (2 * a, a), frequency),
        PaperCase("payload", rf"$\tau_1 = 2\,\tau_2$, with payload, amplitudes $\times{k:g}$", (2 * a * k, a * k),
                  frequency, payload=True),
        PaperCase("ratio2_rigid_joints", r"$\tau_1 = 2\,\tau_2$, rigid joints (reference)", (2 * a, a), frequency,
                  rigid_joints=True),
    ]
    return {c.name: c for c in cases}


def _configuration(configuration: str) -> tuple[float, tuple[float, float]]:
    if not isinstance(configuration, str) or configuration not in CONFIGURATIONS:
        raise ValueError(f"configuration must be one of {sorted(CONFIGURATIONS)}, got {configuration!r}")
    return CONFIGURATIONS[configuration]


def case_params(case: PaperCase, configuration: str = "hanging", n_elements: int = 2) -> ManipulatorParams:
    """Table 1 parameters for ``case`` in the given plane of motion.

    Parameters
    ----------
    case : PaperCase
    configuration : {"hanging", "horizontal-plane", "horizontal-release"}
    n_elements : int
        Elements per link (the paper: 2; 0 gives rigid links, for quick
        studies of the gross motion).

    Notes
    -----
    The paper's potential contains gravity (eqs. 10, 21, with
    ``theta`` from the horizontal), so its runs are in a vertical plane, and it
    says the links "vibrate around [their] initial releasing condition".  Under
    sine torques that only happens about a stable equilibrium: released from the
    horizontal the arm falls (about 8 N m would be needed at joint 1 to hold
    it), and in a horizontal plane a sine torque from rest makes the angles
    drift (mean rate ``A/(J 2 pi f)``).  The default ``configuration`` is
    therefore ``"hanging"``: vertical plane, gravity on, released at rest from
    the hanging equilibrium ``theta = (-90 deg, 0)``.  ``"horizontal-plane"``
    (gravity off, ``theta = 0``) and ``"horizontal-release"`` (gravity on,
    released from the static equilibrium at ``theta = 0``) are available for
    comparison.
    """
    _v.instance("case", case, PaperCase)
    gravity, _ = _configuration(configuration)
    p = dataclasses.replace(ManipulatorParams.paper(payload=case.payload, n_elements=n_elements), gravity=gravity)
    if case.rigid_joints:
        p = p.with_joints(stiffness=math.inf)
    return p


def initial_state(model: FlexibleManipulator, configuration: str = "hanging") -> np.ndarray:
    """The release state: at rest, in static equilibrium at the configuration's angles.

    Hanging, the equilibrium has no bending; released from the horizontal
    under gravity, the links start in their static sag (held, then released).
    """
    _v.instance("model", model, FlexibleManipulator)
    gravity, theta = _configuration(configuration)
    if gravity == 0.0 or model.params.gravity == 0.0:
        return model.rest_state(theta)
    from .equilibrium import static_equilibrium

    return np.asarray(static_equilibrium(model, theta).x, dtype=float)


def run_case(case: PaperCase, duration: float = DURATION, configuration: str = "hanging", *,
             model: FlexibleManipulator | None = None, dt: float = OUTPUT_STEP, n_elements: int = 2,
             rtol: float = 1e-6, atol: float = 1e-8,
             progress: Callable[[float, float], None] | None = None) -> Any:
    """Simulate one case from its release state.

    Parameters
    ----------
    case : PaperCase
    duration : float
        Simulated time [s], > 0.
    configuration : str
        See :data:`CONFIGURATIONS`.
    model : FlexibleManipulator, optional
        A model already built from :func:`case_params` (saves the build).
    dt : float
        Output step [s], > 0.
    n_elements : int
        Elements per link (when ``model`` is not given).
    rtol, atol : float
        CVODES tolerances.
    progress : callable, optional
        ``progress(t_reached, t_end)``, passed to :func:`flexmanip.simulate`.

    Returns
    -------
    SimulationResult
        With ``metadata["case"]``, ``metadata["configuration"]``,
        ``metadata["torque"]`` and ``metadata["simulate_wall_time"]`` [s]
        (including any compilation of the model on first use).
    """
    from .simulate import simulate

    _v.instance("case", case, PaperCase)
    duration = _v.positive("duration", duration)
    dt = _v.real("dt", dt, low=0.0, high=duration, low_inclusive=False)
    _configuration(configuration)
    if model is not None:
        _v.instance("model", model, FlexibleManipulator, what="a FlexibleManipulator or None")
    if model is None:
        model = FlexibleManipulator(case_params(case, configuration, n_elements))
    n = int(round(duration / dt))
    t = np.linspace(0.0, n * dt, n + 1)
    x0 = initial_state(model, configuration)
    start = time.perf_counter()
    res = simulate(model, t, case.torque(), x0=x0, rtol=rtol, atol=atol, progress=progress)
    res.metadata.update(case=case.name, configuration=configuration, torque=case.describe(),
                        simulate_wall_time=time.perf_counter() - start)
    return res


# --------------------------------------------------------------------------
# analysis
# --------------------------------------------------------------------------
def joint_mode_bracket(params: ManipulatorParams, joint: int = 1) -> tuple[float, float]:
    """Analytic bounds of the torsional mode of a flexible joint [Hz].

    The motor shaft ``J_s`` oscillates against the load through ``k_t``:
    ``f = sqrt(k_t (1/J_s + 1/J_load)) / (2 pi)``.  The load inertia lies
    between two limits: the whole arm beyond the spring as one rigid body
    (straight arm, lower frequency) and the bare hub ``J_h`` (the links
    decoupled, upper frequency).

    Parameters
    ----------
    params : ManipulatorParams
    joint : int
        1-based joint number; the joint must be flexible.

    Returns
    -------
    (f_rigid_arm, f_bare_hub) : tuple of float
    """
    _v.instance("params", params, ManipulatorParams)
    joint = _v.integer("joint", joint, low=1, high=params.n_links)
    j = params.joints[joint - 1]
    if j.rigid:
        raise ValueError(f"joint {joint} is rigid: it has no torsional mode")
    # inertia about joint axis `joint` of everything beyond its spring, arm straight and rigid
    J_arm, r0 = 0.0, 0.0   # r0: distance from the axis to the current joint
    for i in range(joint - 1, params.n_links):
        link, jt = params.links[i], params.joints[i]
        if i > joint - 1:
            J_arm += jt.shaft_inertia + (jt.motor_mass + link.hub_mass) * r0**2
        J_arm += link.hub_inertia
        a, b = r0 + link.hub_radius, r0 + link.hub_radius + link.length
        J_arm += link.mass_per_length * (b**3 - a**3) / 3.0
        r0 = b
    J_arm += params.payload.mass * r0**2 + params.payload.inertia
    k, Js, Jh = j.stiffness, j.shaft_inertia, params.links[joint - 1].hub_inertia
    if Js <= 0 or Jh <= 0:
        raise ValueError("joint_mode_bracket needs shaft_inertia > 0 and hub_inertia > 0")
    f_lo = math.sqrt(k * (1 / Js + 1 / J_arm)) / (2 * math.pi)
    f_hi = math.sqrt(k * (1 / Js + 1 / Jh)) / (2 * math.pi)
    return f_lo, f_hi


def _spectrum(t: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Amplitude spectrum of ``y`` (linear trend removed, Hann window)."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if t.size < 8:
        raise ValueError("a spectrum needs at least 8 samples")
    dt = float(np.mean(np.diff(t)))
    y = y - np.polyval(np.polyfit(t, y, 1), t)
    w = np.hanning(y.size)
    amp = 2 * np.abs(np.fft.rfft(y * w)) / w.sum()
    return np.fft.rfftfreq(y.size, dt), amp


def dominant_frequency(t: np.ndarray, y: np.ndarray, band: tuple[float, float]) -> tuple[float, float]:
    """Frequency [Hz] and amplitude of the highest spectral peak of ``y`` in ``band``.

    The peak is refined by parabolic interpolation of the log-amplitude
    (Hann window); the resolution is ``1/duration``.
    """
    t = _v.times("t", t, min_size=8)
    y = _v.real_array("y", y, t.shape, shape_text=f"{t.shape} (like t)")
    band = _v.real_array("band", band, (2,), low=0.0, shape_text="(2,) (low, high) [Hz]")
    if not band[0] < band[1]:
        raise ValueError(f"band must be (low, high) with low < high [Hz], got {tuple(band)}")
    f, a = _spectrum(t, y)
    lo, hi = band
    sel = np.flatnonzero((f >= lo) & (f <= hi))
    if sel.size == 0:
        raise ValueError(f"band {band} Hz holds no frequency of this grid (0..{f[-1]:g} Hz)")
    k = int(sel[np.argmax(a[sel])])
    fk = f[k]
    if 0 < k < f.size - 1 and np.all(a[k - 1:k + 2] > 0):
        l0, l1, l2 = np.log(a[k - 1:k + 2])
        denom = l0 - 2 * l1 + l2
        if denom < 0:
            fk = f[k] + 0.5 * (l0 - l2) / denom * (f[1] - f[0])
    return float(fk), float(a[k])


def swing_sense(res: Any, frequency: float) -> dict[str, np.ndarray]:
    """Sense of the links' motion: mean ``theta_i - theta_i(0)`` [rad].

    ``"first_swing"``: over the first half period of the torque, while every
    torque is positive (the swing the torques drive); ``"run"``: over the
    whole run.  Positive = counter-clockwise.
    """
    from .results import SimulationResult

    _v.instance("res", res, SimulationResult)
    frequency = _v.positive("frequency", frequency)
    n = res.u.shape[1]
    th = np.column_stack([res[f"theta{i + 1}"] for i in range(n)])
    d = th - th[0]
    first = res.t <= 0.5 / frequency
    return {"first_swing": d[first].mean(axis=0), "run": d.mean(axis=0)}


def elastic_frequencies(model: FlexibleManipulator, x: np.ndarray, u: np.ndarray,
                         f_min: float = 5.0) -> np.ndarray:
    """Natural frequencies [Hz] above ``f_min`` of the arm linearised at ``(x, u)``.

    Shafts free (constant torques); ``K = -df/dq`` at zero velocity, so the
    gravity stiffness is included; the slow pendulum modes (< ``f_min``)
    are left out.
    """
    import casadi as ca
    import scipy.linalg

    _v.instance("model", model, FlexibleManipulator)
    x = _v.real_array("x", x, (model.nx,), shape_text=f"({model.nx},) (model.nx)")
    u = _v.real_array("u", u, (model.nu,), shape_text=f"({model.nu},) (model.nu)")
    f_min = _v.real("f_min", f_min, low=0.0)
    s = model.symbols()
    fn = ca.Function("mk", [s["q"], s["qd"], s["u"]], [s["M"], -ca.jacobian(s["f"], s["q"])])
    M, K = (np.asarray(v) for v in fn(x[: model.nq], np.zeros(model.nq), u))
    lam = scipy.linalg.eigvals(0.5 * (K + K.T), M).real
    f = np.sqrt(np.clip(lam, 0.0, None)) / (2 * np.pi)
    return np.sort(f[f > f_min])


@dataclass
class Finding:
    """One finding of the paper, checked.

    Attributes
    ----------
    key : str
        Identifier.
    statement : str
        What the paper says.
    holds : bool
        Whether the simulation supports it.
    evidence : str
        What was measured.
    values : dict
        The numbers behind ``evidence``.
    """

    key: str
    statement: str
    holds: bool
    evidence: str
    values: dict[str, float] = field(default_factory=dict)


def check_findings(results: Mapping[str, Any], cases: Mapping[str, PaperCase] | None = None) -> list[Finding]:
    """Check the paper's findings (design notes §5) on the study's results.

    Parameters
    ----------
    results : mapping case name -> SimulationResult
        Any subset of ``equal``, ``ratio2``, ``payload``,
        ``ratio2_rigid_joints``; each check runs when its cases are there.
    cases : mapping, optional
        The :class:`PaperCase` objects (default :func:`paper_cases`), for
        the torque frequency.

    Returns
    -------
    list of Finding
    """
    from .results import SimulationResult

    if not isinstance(results, Mapping) or not all(isinstance(r, SimulationResult) for r in results.values()):
        raise TypeError(f"results must be a dict of case name -> SimulationResult, got {_v.describe(results)}")
    if cases is not None and (not isinstance(cases, Mapping)
                              or not all(isinstance(c, PaperCase) for c in cases.values())):
        raise TypeError(f"cases must be None or a dict of name -> PaperCase, got {_v.describe(cases)}")
    cases = dict(cases or paper_cases())
    out: list[Finding] = []
    freq = {name: cases[name].frequency if name in cases else TORQUE_FREQUENCY for name in results}

    # 1. joint flexibility: small, high-frequency vibration ------------------
    if "ratio2" in results and "ratio2_rigid_joints" in results:
        rf, rr = results["ratio2"], results["ratio2_rigid_joints"]
        n = min(len(rf.t), len(rr.t))
        t = rf.t[:n]
        f_lo, f_hi = joint_mode_bracket(rf.params)
        band = (f_lo, f_hi)
        v_f, v_r = rf["theta1_dot"][:n], rr["theta1_dot"][:n]
        fp, ap = dominant_frequency(t, v_f, band)
        _, ar = dominant_frequency(t, v_r, band)
        added = v_f - v_r
        small = float(np.max(np.abs(added)) / np.ptp(v_f))
        f_added, _ = dominant_frequency(t, added, (5 * freq["ratio2"], 0.5 / np.mean(np.diff(t))))
        holds = bool(f_lo <= fp <= f_hi and ap > 10 * ar and small < 0.05)
        out.append(Finding(
            "joint_flexibility_hf",
            "joint flexibility adds small-amplitude, high-frequency vibration",
            holds,
            f"theta1_dot with flexible joints has a peak at {fp:.0f} Hz, inside the analytic joint-mode "
            f"bracket [{f_lo:.0f}, {f_hi:.0f}] Hz (shaft against the whole rigid arm / the bare hub); its "
            f"amplitude there is {ap / max(ar, 1e-300):.0f}x the rigid-joint run's. The difference "
            f"flexible - rigid joints is at most {100 * small:.2f}% of the peak-to-peak theta1_dot "
            f"(its strongest component: {f_added:.0f} Hz).",
            {"peak_hz": fp, "f_lo_hz": f_lo, "f_hi_hz": f_hi, "amplitude_ratio": ap / max(ar, 1e-300),
             "relative_size": small, "difference_peak_hz": f_added},
        ))
        # the paper also calls the effect on the tip deflections "pronounced"
        tf, tr = rf.tip_deflection[:n], rr.tip_deflection[:n]
        rel = np.max(np.abs(tf - tr), axis=0) / np.max(np.abs(tf), axis=0)
        out.append(Finding(
            "joint_flexibility_tip",
            "joint torsional flexibility has a pronounced effect on the tip deflections",
            bool(np.all(rel > 0.2)),
            "the tip deflections with flexible and with rigid joints differ by at most "
            + ", ".join(f"{100 * r:.1f}% (link {i + 1})" for i, r in enumerate(rel))
            + " of their peak; counted as pronounced above 20%.",
            {f"relative_difference_link{i + 1}": float(r) for i, r in enumerate(rel)},
        ))

    # 2. payload: larger amplitude, lower frequency --------------------------
    if "ratio2" in results and "payload" in results:
        r0, r1 = results["ratio2"], results["payload"]
        n = min(len(r0.t), len(r1.t))
        t = r0.t[:n]
        nyq = 0.5 / np.mean(np.diff(t))
        w0, w1 = r0.tip_deflection[:n], r1.tip_deflection[:n]
        amp0, amp1 = np.ptp(w0, axis=0), np.ptp(w1, axis=0)
        scale = cases["payload"].amplitude[0] / cases["ratio2"].amplitude[0]
        # vibration frequency: the strongest component well above the torque frequency
        band = (10 * freq["ratio2"], nyq)
        f0 = [dominant_frequency(t, w0[:, i], band)[0] for i in range(w0.shape[1])]
        f1 = [dominant_frequency(t, w1[:, i], band)[0] for i in range(w1.shape[1])]
        out.append(Finding(
            "payload_amplitude",
            "the payload increases the amplitude of the vibrations",
            bool(np.all(amp1 > amp0)),
            "peak-to-peak tip deflection without / with payload: "
            + ", ".join(f"link {i + 1}: {1e3 * a0:.3f} / {1e3 * a1:.3f} mm"
                        for i, (a0, a1) in enumerate(zip(amp0, amp1)))
            + f" (payload torques x{scale:g}; per unit torque the payload changes them by "
            + ", ".join(f"{100 * (a1 / scale / a0 - 1):+.1f}%" for a0, a1 in zip(amp0, amp1)) + ").",
            {**{f"ptp_mm_link{i + 1}": 1e3 * float(a) for i, a in enumerate(amp0)},
             **{f"ptp_mm_payload_link{i + 1}": 1e3 * float(a) for i, a in enumerate(amp1)}},
        ))
        out.append(Finding(
            "payload_frequency_response",
            "the payload decreases the frequency of the oscillations (simulated tip vibration)",
            bool(np.all(np.array(f1) < np.array(f0) - 0.5 / (t[-1] - t[0]))),
            "strongest tip-vibration frequency (above 10x the torque frequency) without / with payload: "
            + ", ".join(f"link {i + 1}: {a:.1f} / {b:.1f} Hz" for i, (a, b) in enumerate(zip(f0, f1)))
            + " (spectral resolution " + f"{1 / (t[-1] - t[0]):.1f} Hz).",
            {**{f"f_hz_link{i + 1}": float(a) for i, a in enumerate(f0)},
             **{f"f_hz_payload_link{i + 1}": float(b) for i, b in enumerate(f1)}},
        ))
        # the natural frequencies behind it, at the release state (elastic modes, > 5 Hz)
        nat = [elastic_frequencies(r.get_model(), r.x[0], r.u[0]) for r in (r0, r1)]
        k = min(nat[0].size, nat[1].size, 6)
        out.append(Finding(
            "payload_frequency_modes",
            "the payload decreases the natural frequencies of the arm (added inertia)",
            bool(k > 0 and np.all(nat[1][:k] < nat[0][:k])),
            "lowest elastic natural frequencies at the release state (motor shafts free, holding torques "
            "constant) without -> with payload: "
            + ", ".join(f"{a:.1f} -> {b:.1f}" for a, b in zip(nat[0][:k], nat[1][:k])) + " Hz.",
            {**{f"f{j + 1}_hz": float(nat[0][j]) for j in range(k)},
             **{f"f{j + 1}_hz_payload": float(nat[1][j]) for j in range(k)}},
        ))

    # 3. senses of rotation ---------------------------------------------------
    senses = {name: swing_sense(results[name], freq[name]) for name in ("equal", "ratio2", "payload")
              if name in results}

    def _fmt(s: dict[str, np.ndarray]) -> str:
        return (f"first swing {np.degrees(s['first_swing'][0]):+.3f} / {np.degrees(s['first_swing'][1]):+.3f} deg, "
                f"run mean {np.degrees(s['run'][0]):+.3f} / {np.degrees(s['run'][1]):+.3f} deg (link 1 / link 2)")

    if "equal" in senses:
        s = senses["equal"]
        out.append(Finding(
            "equal_link1_clockwise",
            "with equal torque amplitudes link 1 turns clockwise",
            bool(s["first_swing"][0] < 0),
            "mean theta_i - theta_i(0): " + _fmt(s) + "; judged on the first swing (t < 1/(2f)).",
            {"first_swing_deg_1": float(np.degrees(s["first_swing"][0])),
             "first_swing_deg_2": float(np.degrees(s["first_swing"][1])),
             "run_mean_deg_1": float(np.degrees(s["run"][0])), "run_mean_deg_2": float(np.degrees(s["run"][1]))},
        ))
    if "ratio2" in senses:
        s = senses["ratio2"]
        ratio = ""
        if "equal" in senses:
            ratio = (f"; link 1's first swing is {abs(s['first_swing'][0]) / abs(senses['equal']['first_swing'][0]):.2f}"
                     "x as large as with equal amplitudes")
        out.append(Finding(
            "ratio2_both_counterclockwise",
            "with tau1 = 2 tau2 both links turn counter-clockwise",
            bool(np.all(s["first_swing"] > 0)),
            "mean theta_i - theta_i(0): " + _fmt(s) + ratio + ".",
            {"first_swing_deg_1": float(np.degrees(s["first_swing"][0])),
             "first_swing_deg_2": float(np.degrees(s["first_swing"][1])),
             "run_mean_deg_1": float(np.degrees(s["run"][0])), "run_mean_deg_2": float(np.degrees(s["run"][1]))},
        ))
    if "ratio2" in senses and "payload" in senses:
        s0, s1 = senses["ratio2"], senses["payload"]
        out.append(Finding(
            "payload_reverses_link2",
            "with the payload the sense of the second link's angular position reverses",
            bool(np.sign(s1["first_swing"][1]) != np.sign(s0["first_swing"][1])),
            f"link 2 first swing without / with payload: {np.degrees(s0['first_swing'][1]):+.3f} / "
            f"{np.degrees(s1['first_swing'][1]):+.3f} deg; run mean {np.degrees(s0['run'][1]):+.3f} / "
            f"{np.degrees(s1['run'][1]):+.3f} deg.",
            {"first_swing_deg_2": float(np.degrees(s0["first_swing"][1])),
             "first_swing_deg_2_payload": float(np.degrees(s1["first_swing"][1]))},
        ))
    return out


def findings_table(findings: Iterable[Finding]) -> str:
    """The findings as a Markdown table.

    Parameters
    ----------
    findings : iterable of Finding
        From :func:`check_findings`.

    Returns
    -------
    str
    """
    findings = list(findings) if not isinstance(findings, (str, bytes, Finding)) and hasattr(findings, "__iter__") \
        else None
    if findings is None or not all(isinstance(f, Finding) for f in findings):
        raise TypeError("findings must be an iterable of Finding (from check_findings)")
    rows = ["| finding (paper) | holds | evidence |", "|---|---|---|"]
    for f in findings:
        rows.append(f"| {f.statement} | {'yes' if f.holds else 'no'} | {f.evidence} |")
    return "\n".join(rows)


# --------------------------------------------------------------------------
# the whole study
# --------------------------------------------------------------------------
@dataclass
class PaperStudy:
    """Results of :func:`run_paper`.

    Attributes
    ----------
    results : dict case name -> SimulationResult
    models : dict case name -> FlexibleManipulator
    cases : dict case name -> PaperCase
    findings : list of Finding
    files : list of Path
        Every file written.
    configuration : str
    wall_time : float
        Seconds for the whole study.
    timings : dict case name -> dict
        Wall time [s] of each case's stages: ``build`` (the model),
        ``simulate`` and ``write`` (figures and data files).
    """

    results: dict[str, Any]
    models: dict[str, FlexibleManipulator]
    cases: dict[str, PaperCase]
    findings: list[Finding]
    files: list[Path]
    configuration: str
    wall_time: float
    timings: dict[str, dict[str, float]] = field(default_factory=dict)


def _figure_data(model: FlexibleManipulator, res: Any) -> tuple[list[str], np.ndarray]:
    """Columns of the figures: time, torques, angles, rates, tip deflections, torsion."""
    n = model.nu
    names = ["t"] + [f"tau{i + 1}" for i in range(n)]
    cols = [res.t] + [res.u[:, i] for i in range(n)]
    for i in range(n):
        names += [f"theta{i + 1}", f"theta{i + 1}_dot"]
        cols += [res[f"theta{i + 1}"], res[f"theta{i + 1}_dot"]]
    tips = res.tip_deflection
    for i in range(n):
        names.append(f"tip_deflection{i + 1}")
        cols.append(tips[:, i])
    for i in range(n):
        if f"psi{i + 1}" in res.state_names:
            names += [f"psi{i + 1}", f"psi{i + 1}_dot"]
            cols += [res[f"psi{i + 1}"], res[f"psi{i + 1}_dot"]]
    return names, np.column_stack(cols)


def _write_csv(path: Path, names: list[str], data: np.ndarray, comment: str) -> Path:
    with open(path, "w", newline="") as fh:
        fh.write("# " + comment.replace("\n", " ") + "\n")
        fh.write(",".join(names) + "\n")
        np.savetxt(fh, data, delimiter=",", fmt="%.10g")
    return path


def _units_comment() -> str:
    return ("units: t [s], tau [N m], theta [rad], theta_dot [rad/s], tip_deflection [m], psi [rad], "
            "psi_dot [rad/s]")


def write_case_outputs(out: Path, case: PaperCase, model: FlexibleManipulator, res: Any,
                       configuration: str) -> list[Path]:
    """Figures (PNG) and data (CSV) of one case into ``out / case.name``.

    ``overview.png`` holds the paper's figure set; ``torques.png``,
    ``angles.png``, ``velocities.png``, ``tip_deflections.png``,
    ``torsion.png`` (flexible joint 1) and ``configuration.png`` are its
    panels, cut out of the one drawing (:func:`flexmanip.plotting.save_panels`).
    """
    from . import plotting as pl

    d = Path(out) / case.name
    d.mkdir(parents=True, exist_ok=True)
    files: list[Path] = []
    names, data = _figure_data(model, res)
    files.append(_write_csv(d / "figures.csv", names, data,
                            f"flexmanip paper study, case {case.name}: {case.describe()}; configuration "
                            f"{configuration}; {_units_comment()}"))
    files.append(res.save(d / "result.npz"))
    # the overview holds every figure of the case as a panel: drawn once, its panels are cut out of it
    from matplotlib.figure import Figure

    rows = 4 if "psi1" in res.state_names else 3
    fig = pl.plot_overview(res, model, title=f"Nahvi & Ahmadi study, {case.label()} [{configuration}]",
                           fig=Figure(figsize=(12, 1.0 + 3.2 * rows)))          # laid out by save_panels
    grid = [a for a in fig.axes if a.get_subplotspec() is not None]     # the insets are not panels
    panels = {d / "torques.png": grid[:1], d / "angles.png": grid[1:2], d / "velocities.png": grid[2:3],
              d / "tip_deflections.png": grid[3:4]}
    if "psi1" in res.state_names:
        panels[d / "torsion.png"] = grid[4:6]
    panels[d / "configuration.png"] = [grid[-2]]
    files += pl.save_panels(fig, d / "overview.png", panels)
    return files


def plot_joint_flexibility(flexible: Any, rigid: Any, fig: Any = None) -> Any:
    """Spectrum of ``theta1_dot`` with flexible and rigid joints, and their difference in time.

    Parameters
    ----------
    flexible, rigid : SimulationResult
        The same case with flexible joints and with rigid joints (``ratio2``
        and ``ratio2_rigid_joints`` of the study).
    fig : matplotlib.figure.Figure, optional
        Draw into this (empty) figure; default a new 7 x 6.4 in figure with
        constrained layout.

    Returns
    -------
    matplotlib.figure.Figure
        With two axes: the spectra (log scale, the analytic joint-mode
        bracket shaded) and ``theta1_dot(flexible) - theta1_dot(rigid)``.
    """
    _check_runs(("flexible", flexible), ("rigid", rigid))
    if flexible.params is None:
        raise ValueError("flexible must carry its parameters (a result of flexmanip.simulate or a loaded "
                         "file), got one with params=None")
    fig = _figure(fig)
    a0, a1 = fig.subplots(2, 1)
    f_lo, f_hi = joint_mode_bracket(flexible.params)
    for res, lab in ((flexible, "flexible joints ($k_t$ = 33000 N m/rad)"), (rigid, "rigid joints")):
        f, a = _spectrum(res.t, res["theta1_dot"])
        a0.semilogy(f[1:], a[1:], lw=0.8, label=lab)
    a0.axvspan(f_lo, f_hi, color="C2", alpha=0.15, label="analytic joint-mode bracket")
    a0.set_xlabel("frequency [Hz]")
    a0.set_ylabel(r"amplitude of $\dot\theta_1$ [rad/s]")
    a0.set_title(r"Spectrum of $\dot\theta_1$, $\tau_1 = 2\tau_2$: joint flexibility adds a high-frequency mode", y=1.0)
    a0.grid(True, alpha=0.3)
    a0.legend(fontsize="small")
    n = min(len(flexible.t), len(rigid.t))
    a1.plot(flexible.t[:n], flexible["theta1_dot"][:n] - rigid["theta1_dot"][:n], lw=0.6)
    a1.set_xlabel("time t [s]")
    a1.set_ylabel(r"$\Delta\dot\theta_1$ [rad/s]")
    a1.set_title(r"$\dot\theta_1$(flexible joints) $-$ $\dot\theta_1$(rigid joints)", y=1.0)
    a1.grid(True, alpha=0.3)
    return fig


def plot_payload_effect(without: Any, with_payload: Any, fig: Any = None) -> Any:
    """Tip deflections of every link per unit torque, without and with the payload.

    The study drives the payload case with larger torques, so each run's tip
    deflection is divided by its own torque amplitude ``max |tau_1|`` (as
    ``findings.md`` does): the curves compare the arms, not the torques.

    Parameters
    ----------
    without, with_payload : SimulationResult
        The study's ``ratio2`` and ``payload`` cases.
    fig : matplotlib.figure.Figure, optional
        Draw into this (empty) figure; default a new 7 x 6.4 in figure with
        constrained layout.

    Returns
    -------
    matplotlib.figure.Figure
        One axes per link (shared time axis).
    """
    _check_runs(("without", without), ("with_payload", with_payload))
    fig = _figure(fig)
    n_links = without.tip_deflection.shape[1]
    axs = np.atleast_1d(fig.subplots(n_links, 1, sharex=True))
    amp = [max(float(np.max(np.abs(r.u[:, 0]))), 1e-300) for r in (without, with_payload)]
    for i, ax in enumerate(axs):
        for res, a, lab in ((without, amp[0], "no payload"), (with_payload, amp[1], "with payload")):
            ax.plot(res.t, 1e3 * res.tip_deflection[:, i] / a, lw=0.8,
                    label=f"{lab} ($\\max|\\tau_1|$ = {a:.3g} N m)")
        ax.set_ylabel(f"link {i + 1}: $w_{{tip}}/\\max|\\tau_1|$ [mm/(N m)]")
        ax.grid(True, alpha=0.3)
        ax.tick_params(labelbottom=True)
    from matplotlib.layout_engine import ConstrainedLayoutEngine

    fig.suptitle("Effect of the payload: tip deflections per unit torque amplitude")
    if isinstance(fig.get_layout_engine(), ConstrainedLayoutEngine):   # one legend for every panel, below them
        fig.legend(*axs[0].get_legend_handles_labels(), loc="outside lower center", ncols=2, fontsize="small")
    else:
        axs[0].legend(fontsize="small", loc="best")
    axs[-1].set_xlabel("time t [s]")
    return fig


def _check_runs(*named: tuple[str, Any]) -> None:
    """Results of arms with the same number of joints, checked before any drawing."""
    from .results import SimulationResult

    for name, res in named:
        _v.instance(name, res, SimulationResult)
    (n0, r0), (n1, r1) = named
    if r0.u.shape[1] != r1.u.shape[1]:
        raise ValueError(f"{n0} and {n1} must be runs of arms with the same number of joints, got "
                         f"{r0.u.shape[1]} and {r1.u.shape[1]}")


def _figure(fig: Any) -> Any:
    from . import plotting as pl

    pl._check_figure("fig", fig)
    if fig is None:
        return pl._pyplot().figure(figsize=(7, 6.4), layout="constrained")
    return fig


def write_findings_figures(out: Path, study_results: Mapping[str, Any]) -> list[Path]:
    """Comparison figures: theta1_dot spectra with flexible/rigid joints; tip deflections without/with payload.

    Parameters
    ----------
    out : Path
        Directory the PNG files are written to.
    study_results : mapping of str to SimulationResult
        The study's results by case name (``ratio2``, ``ratio2_rigid_joints``, ``payload``).

    Returns
    -------
    list of Path
        ``findings_joint_flexibility.png`` and ``findings_payload.png``, for the cases present.
    """
    from . import plotting as pl

    files: list[Path] = []
    out = Path(out)
    if "ratio2" in study_results and "ratio2_rigid_joints" in study_results:
        fig = plot_joint_flexibility(study_results["ratio2"], study_results["ratio2_rigid_joints"])
        files += pl.save_panels(fig, out / "findings_joint_flexibility.png")      # one draw
    if "ratio2" in study_results and "payload" in study_results:
        fig = plot_payload_effect(study_results["ratio2"], study_results["payload"])
        files += pl.save_panels(fig, out / "findings_payload.png")
    return files


def _case_job(case: PaperCase, duration: float, configuration: str, out: Path, figures: bool,
              progress: Callable[[float, float], None] | None = None) -> tuple[Any, list[Path], dict[str, float]]:
    """One case: build its model, simulate it and write its files; returns (result, files, stage timings [s])."""
    t0 = time.perf_counter()
    model = FlexibleManipulator(case_params(case, configuration))
    t1 = time.perf_counter()
    res = run_case(case, duration, configuration, model=model, progress=progress)
    t2 = time.perf_counter()
    if figures:
        files = write_case_outputs(out, case, model, res, configuration)
    else:
        d = out / case.name
        d.mkdir(parents=True, exist_ok=True)
        names, data = _figure_data(model, res)
        files = [_write_csv(d / "figures.csv", names, data, f"case {case.name}; {_units_comment()}")]
    return res, files, {"build": t1 - t0, "simulate": t2 - t1, "write": time.perf_counter() - t2}


def _worker_job(case: PaperCase, duration: float, configuration: str, out: Path,
                figures: bool) -> tuple[Any, list[Path], dict[str, float]]:
    """:func:`_case_job` in a worker process: the result travels back without its model (rebuilt on demand)."""
    import matplotlib

    matplotlib.use("Agg", force=True)     # a worker only writes files
    res, files, timing = _case_job(case, duration, configuration, out, figures)
    return dataclasses.replace(res, model=None), files, timing


def _pool(workers: int) -> Any:
    """A process pool of ``workers``, forked where the platform allows it (no re-import in the workers)."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    method = "fork" if "fork" in mp.get_all_start_methods() else None
    return ProcessPoolExecutor(workers, mp_context=mp.get_context(method))


def run_paper(out: str | Path, duration: float = DURATION, configuration: str = "hanging",
              cases: Mapping[str, PaperCase] | None = None, *, figures: bool = True, animate: bool = False,
              workers: int | None = None, log: Callable[[str], None] | None = print) -> PaperStudy:
    """Run the whole study and write its figures (PNG), data (CSV) and findings.

    The cases are independent: they run in ``workers`` processes at once,
    each simulating its case and drawing its figures (drawing takes most of
    the time).

    Parameters
    ----------
    out : str or Path
        Output directory (created). One sub-directory per case with
        ``figures.csv`` (the plotted data), ``result.npz`` (the full
        :class:`SimulationResult`) and the PNG figures; at the top
        ``findings.md``, ``findings.csv`` and the comparison figures.
    duration : float
        Simulated time per case [s], >= 0.01.
    configuration : str
        See :data:`CONFIGURATIONS`.
    cases : mapping, optional
        Default :func:`paper_cases`.
    figures : bool
        Write the PNG figures (False: data and findings only).
    animate : bool
        Also write ``ratio2/animation.gif``.
    workers : int, optional
        Processes that run the cases (>= 1); default one per CPU core, at
        most one per case.  1 runs everything in this process (and reports
        the progress of each simulation).
    log : callable or None
        Progress messages (default ``print``).

    Returns
    -------
    PaperStudy
    """
    import os

    duration = _v.real("duration (>= 0.01 s: the spectra need samples)", duration, low=0.01)
    figures = _v.boolean("figures", figures)
    animate = _v.boolean("animate", animate)
    _v.callable_("log", log, signature="log(message)", allow_none=True)
    if workers is not None:
        workers = _v.integer("workers", workers, low=1)
    if cases is not None:
        if not isinstance(cases, Mapping) or not all(isinstance(c, PaperCase) for c in cases.values()):
            raise TypeError(f"cases must be a dict of name -> PaperCase, got {_v.describe(cases)}")
    start = time.perf_counter()
    say = log or (lambda msg: None)
    cases = dict(cases or paper_cases())
    _configuration(configuration)
    out = Path(_v.path_like("out", out))
    out.mkdir(parents=True, exist_ok=True)
    n_workers = min(workers or os.cpu_count() or 1, len(cases))
    results: dict[str, Any] = {}
    timings: dict[str, dict[str, float]] = {}
    files: list[Path] = []
    tags = {name: f"[{k}/{len(cases)}] {name}" for k, name in enumerate(cases, start=1)}
    for name, case in cases.items():
        say(f"{tags[name]}: {case.describe()}, {duration:g} s simulated ...")

    def _done(name: str, res: Any, written: list[Path], timing: dict[str, float]) -> None:
        if not res.success:
            say(f"    {tags[name]}: integration failed: {res.message}")
        results[name], timings[name] = res, timing
        files.extend(written)
        say(f"    {tags[name]}: done in {sum(timing.values()):.1f} s (model {timing['build']:.1f} s, simulation "
            f"{timing['simulate']:.1f} s, files {timing['write']:.1f} s)")

    if n_workers == 1:
        for name, case in cases.items():
            t0, last = time.perf_counter(), [0.0]

            def _progress(t_now: float, t_end: float, tag: str = tags[name]) -> None:
                if t_now - last[0] >= 0.25 * t_end - 1e-12 or t_now >= t_end:
                    last[0] = t_now
                    say(f"    {tag}: t = {t_now:.2f} / {t_end:.2f} s ({time.perf_counter() - t0:.1f} s)")

            _done(name, *_case_job(case, duration, configuration, out, figures, _progress if log else None))
    else:
        from concurrent.futures import as_completed

        with _pool(n_workers) as pool:
            jobs = {pool.submit(_worker_job, case, duration, configuration, out, figures): name
                    for name, case in cases.items()}
            for job in as_completed(jobs):
                _done(jobs[job], *job.result())
    results = {name: results[name] for name in cases}           # in the order of the cases
    models = {name: res.get_model() for name, res in results.items()}
    findings = check_findings(results, cases)
    if figures:
        files += write_findings_figures(out, results)
    if animate and "ratio2" in results:
        from .animation import animate as _animate

        say("animation of ratio2 ...")
        files.append(_animate(models["ratio2"], results["ratio2"], out / "ratio2" / "animation.gif"))
    files += _write_findings(out, findings, cases, configuration, duration)
    wall = time.perf_counter() - start
    say(f"findings: {sum(f.holds for f in findings)} of {len(findings)} hold (see {out / 'findings.md'})")
    say(f"wrote {len(files)} files to {out} in {wall:.1f} s")
    return PaperStudy(results, models, cases, findings, files, configuration, wall, timings)


def _write_findings(out: Path, findings: list[Finding], cases: Mapping[str, PaperCase], configuration: str,
                    duration: float) -> list[Path]:
    gravity, theta = _configuration(configuration)
    lines = [
        "# Nahvi & Ahmadi, reproduced: the paper's findings checked",
        "",
        f"Configuration `{configuration}`: gravity {gravity:g} m/s^2 along -Y, released at rest from "
        f"theta = ({', '.join(f'{math.degrees(v):g}' for v in theta)}) deg. "
        f"Duration {duration:g} s, CVODES rtol 1e-6, atol 1e-8, two elements per link (Table 1 arm).",
        "",
        "Torque profiles (the paper does not give them):",
        "",
    ]
    lines += [f"* `{c.name}`: {c.describe()}" for c in cases.values()]
    lines += ["", findings_table(findings), ""]
    lines += [
        "Notes.",
        "",
        "* Plane of motion: the paper's potential has gravity (eqs. 10, 21) and its links 'vibrate around their "
        "initial releasing condition', which under sine torques needs a stable start: hence `hanging` by default "
        "(`--configuration horizontal-plane` / `horizontal-release` for the other readings).",
        "* The senses of rotation are judged on the first swing (t < 1/(2f)), while the torques push. "
        "Equal amplitudes turn link 1 clockwise when inertia dominates (link 2's reaction); tau1 = 2 tau2 "
        "turns both links counter-clockwise when gravity dominates (quasi-static K^-1 tau). Hanging, both hold "
        "only for torque frequencies between the two pendulum modes (about 0.75-1 Hz); in a horizontal plane "
        "tau1 = 2 tau2 turns link 1 clockwise (2 < M12/M22 = 2.25). See notebooks/01_paper_reproduction.ipynb.",
        "* The payload lowers every elastic natural frequency (motor shafts free, at the release state); the "
        "strongest tip vibration of the hanging arm "
        "stays at ~55 Hz (mode 1 without payload, mode 2 with it), so the dominant frequency does not drop.",
        "",
    ]
    md = out / "findings.md"
    md.write_text("\n".join(lines))
    csv = out / "findings.csv"
    with open(csv, "w") as fh:
        fh.write("key,holds,statement\n")
        for f in findings:
            fh.write(f"{f.key},{int(f.holds)},\"{f.statement}\"\n")
    return [md, csv]
