"""Command line: ``flexmanip <command> ...``.

Each command is a small function ``_cmd_<name>(args)`` registered in
:func:`build_parser`; heavy imports happen inside the command so that
``flexmanip --help`` is instant.

Angles on the command line are in radians, like the Python API; any angle
value may instead carry an explicit ``deg`` suffix (``--goal 90deg 45deg``,
``--theta 0.5 30deg``).
"""

from __future__ import annotations

import argparse
import math
import re
import sys
from typing import Sequence

from . import _validate as _v
from .params import ManipulatorParams

__all__ = ["main", "build_parser", "angle"]


def load_params(preset: str | None, toml: str | None, payload: bool) -> ManipulatorParams:
    """Parameters from ``--toml FILE`` or from the named preset (``paper``)."""
    if toml:
        try:
            return ManipulatorParams.from_toml(toml)
        except OSError as exc:
            raise SystemExit(f"flexmanip: cannot read --toml {toml}: {exc.strerror or exc}") from None
        except ValueError as exc:    # bad TOML syntax (tomllib.TOMLDecodeError) or invalid parameters
            raise SystemExit(f"flexmanip: --toml {toml}: {exc}") from None
    if preset in (None, "paper"):
        return ManipulatorParams.paper(payload=payload)
    raise SystemExit(f"flexmanip: unknown preset {preset!r}; available: paper")


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default="paper", help="parameter preset (default: paper)")
    p.add_argument("--toml", metavar="FILE", help="read the parameters from a TOML file instead")
    p.add_argument("--payload", action="store_true", help="with the preset's payload")


def _cmd_info(args: argparse.Namespace) -> int:
    from .model import FlexibleManipulator

    params = load_params(args.preset, args.toml, args.payload)
    model = FlexibleManipulator(params)
    print(model.summary())
    try:
        from .modal import natural_frequencies
    except ImportError:  # modal analysis not available
        return 0
    import numpy as np

    try:
        freqs = np.asarray(natural_frequencies(model)) / (2 * np.pi)
    except (ValueError, RuntimeError) as exc:      # e.g. no static equilibrium (a buckling arm)
        print(f"  natural frequencies not available: {exc}")
        return 0
    print("  lowest natural frequencies [Hz]: " + ", ".join(f"{f:.2f}" for f in freqs[:6]))
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    import dataclasses

    import numpy as np

    from .model import FlexibleManipulator
    from .modal import modal_analysis

    params = load_params(args.preset, args.toml, args.payload)
    if args.elements is not None:
        if args.elements < 0:
            raise SystemExit(f"flexmanip modes: --elements must be >= 0, got {args.elements}")
        params = params.with_links(n_elements=args.elements)
    if args.no_gravity:
        params = dataclasses.replace(params, gravity=0.0)
    if args.n < 1:
        raise SystemExit(f"flexmanip modes: --n must be >= 1, got {args.n}")
    if args.spin is not None and params.gravity != 0.0:
        raise SystemExit("flexmanip modes: --spin needs a horizontal plane; add --no-gravity")
    model = FlexibleManipulator(params)
    x = None
    if args.theta is not None:
        if len(args.theta) != model.nu:
            raise SystemExit(f"flexmanip modes: --theta needs {model.nu} angles, got {len(args.theta)}")
        from .equilibrium import static_equilibrium

        try:
            x = static_equilibrium(model, np.asarray(args.theta, dtype=float)).x
        except (ValueError, RuntimeError) as exc:
            raise SystemExit(f"flexmanip modes: --theta: {exc}") from None
    import warnings

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # unstable modes are printed below
            res = modal_analysis(model, x=x, lock_motors=args.lock_motors, spin_rate=args.spin)
    except (ValueError, RuntimeError) as exc:
        raise SystemExit(f"flexmanip modes: {exc}") from None
    shafts = "locked" if args.lock_motors else "free (constant torques)"
    where = "steady spin %.3g rad/s" % args.spin if args.spin is not None else "static equilibrium"
    print(f"{model!r}: {where}, gravity {params.gravity} m/s^2, shafts {shafts}")
    if res.n_rigid:
        extra = ""
        if res.rigid_frequencies.size:
            extra = " (restored by gravity/spin only: " + ", ".join(
                f"{w / (2 * np.pi):.3g}" for w in res.rigid_frequencies) + " Hz)"
        print(f"rigid-body modes excluded: {res.n_rigid}{extra}")
    if res.unstable_rates.size:
        print("UNSTABLE equilibrium (free shafts under constant torques): growth rates "
              + ", ".join(f"{r:.3g}" for r in res.unstable_rates) + " 1/s; try --lock-motors")
    print("kinetic-energy shares per mode:")
    print(res.table(args.n))
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    from .paper import CONFIGURATIONS, run_paper

    if not (args.duration > 0):
        raise SystemExit(f"flexmanip paper: --duration must be > 0 s, got {args.duration}")
    if args.configuration not in CONFIGURATIONS:
        raise SystemExit(f"flexmanip paper: --configuration must be one of {', '.join(CONFIGURATIONS)}")
    try:
        study = run_paper(args.out, duration=args.duration, configuration=args.configuration,
                          animate=args.animate, log=None if args.quiet else print)
    except ValueError as exc:
        raise SystemExit(f"flexmanip paper: {exc}") from None
    except OSError as exc:          # e.g. --out names an existing file, or no write permission
        raise SystemExit(f"flexmanip paper: cannot write to --out {args.out}: {exc}") from None
    if args.quiet:
        print(f"wrote {len(study.files)} files to {args.out} in {study.wall_time:.1f} s")
    failed = [name for name, res in study.results.items() if not res.success]
    if failed:
        print(f"flexmanip paper: integration failed for {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


class _AngleError(argparse.ArgumentTypeError, ValueError):
    """A text that is not an angle: an :class:`argparse.ArgumentTypeError` (argparse prints its message)
    and a :class:`ValueError` (what every other flexmanip function raises for a bad value)."""


def angle(text: str) -> float:
    """argparse type: an angle in radians, or in degrees with a ``deg`` suffix.

    Parameters
    ----------
    text : str
        ``"1.5708"`` (radians), ``"90deg"`` / ``"90 deg"`` / ``"-45DEG"`` (degrees); an
        optional ``rad`` suffix is accepted too.

    Returns
    -------
    float
        The angle in radians (finite).

    Raises
    ------
    TypeError
        If ``text`` is not a ``str`` (a number is refused too: the unit would be a guess).
    ValueError
        If ``text`` is not a finite angle; the error is also an :class:`argparse.ArgumentTypeError`,
        so that argparse prints its message.
    """
    _v.instance("text", text, str, what="a str (an angle such as '1.5708' or '90deg')")
    raw = text.strip()
    low = raw.lower()
    factor = 1.0
    if low.endswith("deg"):
        raw, factor = raw[:-3].strip(), math.pi / 180.0
    elif low.endswith("rad"):
        raw = raw[:-3].strip()
    try:
        value = float(raw)
    except ValueError:
        raise _AngleError(f"text must be an angle in rad (e.g. 1.5708) or with a deg suffix "
                         f"(e.g. 90deg), got {text!r}") from None
    if not math.isfinite(value):
        raise _AngleError(f"text must be a finite angle, got {text!r}")
    return value * factor


# negative angles with a unit suffix ("-45deg") are values, not options: argparse's own test only knows
# plain numbers (private attribute, present in Python 3.10-3.13; without it "--goal=-45deg" still works)
_NEGATIVE_VALUE = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?\s*(deg|rad)?$", re.IGNORECASE)


def _accept_negative_angles(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = _NEGATIVE_VALUE
    return parser


def _positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _positive_float(text: str) -> float:
    """argparse type: a finite number > 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (value > 0 and math.isfinite(value)):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text}")
    return value


def _non_negative_int(text: str) -> int:
    """argparse type: an integer >= 0."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be an integer >= 0, got {value}")
    return value


def _finite_float(text: str) -> float:
    """argparse type: a finite number (``nan`` and ``inf`` refused)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be a finite number, got {text}")
    return value


def _optimizer_model(kind: str, model, params, start, goal):
    """The model ``flexmanip optimize`` hands the collocation optimiser."""
    import dataclasses

    from .model import FlexibleManipulator

    if kind == "default":
        return None                      # ocp.RestToRest picks it: the floating-frame modal model
    if kind == "full":
        return model
    if kind == "no-stiffening":
        return FlexibleManipulator(dataclasses.replace(params, stiffening=False))
    if kind == "modal":
        from .reduction import reduce_model
        return reduce_model(model, n_modes=2, at=[start, goal])
    # rigid links and joints: limits and effort; the vibration is removed by ocp.refine
    return FlexibleManipulator(params.with_joints(stiffness=float("inf")).with_links(n_elements=0))


def _cmd_optimize(args: argparse.Namespace) -> int:
    """Rest-to-rest torque shaping (the ``ocp`` package): CSV, plots, residual-vibration report."""
    import dataclasses
    import os

    import numpy as np

    import ocp  # the optimiser package sits above flexmanip; imported only here

    from .model import FlexibleManipulator

    params = load_params(args.preset, args.toml, args.payload)
    if args.no_gravity:
        params = dataclasses.replace(params, gravity=0.0)
    model = FlexibleManipulator(params)
    n = model.nu
    start = list(args.start) if args.start else [0.0] * n
    if len(args.goal) != n or len(start) != n:
        raise SystemExit(f"flexmanip optimize: --goal and --start need {n} angles")
    limits = args.torque_limit if args.torque_limit else [float("inf")]
    limits = limits * n if len(limits) == 1 else limits
    rate = args.torque_rate_limit
    rate = None if not rate else (rate * n if len(rate) == 1 else rate)
    try:
        if args.method == "smooth":
            prob = ocp.RestToRest(model, start, args.goal, args.duration, torque_limit=limits,
                                  torque_rate_limit=rate, method=ocp.SmoothTrajectory(order=args.smooth_order))
            first = prob.solve(correction=ocp.FullModelCorrection(max_rounds=0))   # checked; refined below
            kind = f"rigid arm, smooth trajectory of order {args.smooth_order}"
        else:
            kind = "full" if args.full_optimizer_model else args.optimizer_model
            prob = ocp.RestToRest(model, start, args.goal, args.duration, intervals=args.intervals,
                                  torque_limit=limits, torque_rate_limit=rate,
                                  optimizer_model=_optimizer_model(kind, model, params, start, args.goal),
                                  degree=args.degree)
            first = prob.solve(args.solver, correction=ocp.FullModelCorrection(
                rest_tolerance=args.rest_tol, max_rounds=0 if args.no_correct else 5))
    except (TypeError, ValueError) as exc:     # limits, angles, duration, order out of range
        raise SystemExit(f"flexmanip optimize: {exc}") from None
    lines = [f"optimiser model: {kind}; solver: {first.solver}, status: {first.status}, iterations: "
             f"{first.iterations}, solve time: {first.wall_time:.2f} s, violated: {', '.join(first.violated) or 'none'}"]
    sol = first
    if args.method == "smooth":
        lines[0] += " (a rigid-arm design: it ends near the goal on the full model until refined)"
    lines.append(f"full model: {first.message}")
    if args.method == "smooth" and not args.no_refine:
        # the smooth move misses the goal slightly (a rigid-arm design): slow sines correct that; with them
        # the paper arm's reference move needs 8 full-model runs (measured)
        sol = ocp.refine(prob, first, n_modes=args.refine_modes, n_basis=args.refine_knots, n_smooth=3,
                         iterations=10, tol=args.refine_tol)
        lines.append(f"refine on the full model: {sol.status}, largest terminal residual row per run "
                     f"{', '.join(f'{a:.2e}' for a in sol.refine_history)} m, {sol.refine_time:.2f} s, "
                     f"violated: {', '.join(sol.violated) or 'none'}")
    os.makedirs(args.out, exist_ok=True)
    sol.save_csv(os.path.join(args.out, "torque.csv"))
    moves = {"ocp": sol.profile, "unshaped": ocp.unshaped_move(model, start, args.goal, args.duration)}
    if not args.no_baselines:
        moves["zvd"] = ocp.shaped_move(model, start, args.goal, args.duration, shaper="zvd")
    results = {}
    for name, prof in moves.items():
        r = ocp.residual_vibration(model, prof, args.duration, settle=args.settle, goal=args.goal)
        results[name] = r
        lines.append(f"{name:9s} " + r.summary())
    report = "\n".join(lines)
    with open(os.path.join(args.out, "report.txt"), "w") as fh:
        fh.write(report + "\n")
    print(report)
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ocp.plotting import compare_moves
        fig = compare_moves(results, goal=args.goal, reference="unshaped")
        fig.savefig(os.path.join(args.out, "optimize.png"), dpi=120)
        plt.close(fig)
    except ImportError:  # pragma: no cover
        pass
    return 0 if sol.success else 1


def _cmd_cache(args: argparse.Namespace) -> int:
    import os

    from . import codegen

    d = codegen.cache_dir()
    libs = sorted(d.glob("flexmanip_*.*")) if d.is_dir() else []
    print(f"cache directory: {d}  (set FLEXMANIP_CACHE_DIR to move it)")
    print(f"C compiler: {codegen.find_compiler() or 'none found (CasADi VM is used)'}")
    off = os.environ.get("FLEXMANIP_NO_COMPILE", "").strip() not in ("", "0")
    print(f"compilation: {'off (FLEXMANIP_NO_COMPILE)' if off else 'on'}")
    print(f"libraries: {len(libs)}, {sum(f.stat().st_size for f in libs) / 1e6:.1f} MB")
    if args.clear:
        print(f"removed {codegen.clear_cache()} libraries")
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every command."""
    parser = argparse.ArgumentParser(
        prog="flexmanip", description="Flexible robot manipulators: simulation, modes, torque shaping. "
        "Angles are in radians; append deg for degrees (90deg)."
    )
    from . import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="print the model summary (coordinates, sizes, lowest frequencies)")
    _add_model_args(p)
    p.set_defaults(func=_cmd_info)

    p = _accept_negative_angles(
        sub.add_parser("modes", help="natural frequencies [Hz] and kinetic-energy shares of the modes"))
    _add_model_args(p)
    p.add_argument("--n", type=_positive_int, default=10, help="number of modes printed (default 10)")
    p.add_argument("--lock-motors", action="store_true", help="hold the motor shafts (default: free)")
    p.add_argument("--elements", type=_non_negative_int, metavar="N",
                   help="elements per link (default: from the parameters)")
    p.add_argument("--theta", type=angle, nargs="+", metavar="RAD",
                   help="shaft angles of the equilibrium [rad, or with a deg suffix: 30deg] (default 0)")
    p.add_argument("--spin", type=_finite_float, metavar="RAD_S",
                   help="joint 1 spinning at this rate [rad/s], rotating frame (needs --no-gravity)")
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.set_defaults(func=_cmd_modes)

    p = sub.add_parser("paper", help="reproduce the Nahvi & Ahmadi study: figures (PNG), data (CSV), findings")
    p.add_argument("--out", default="paper_results", metavar="DIR", help="output directory (default: paper_results)")
    p.add_argument("--duration", type=_positive_float, default=2.0, metavar="S",
                   help="simulated time per case [s] (default 2)")
    p.add_argument("--configuration", default="hanging",
                   choices=("hanging", "horizontal-plane", "horizontal-release"), help="hanging (default: vertical plane, released hanging), horizontal-plane (no gravity) "
                        "or horizontal-release (vertical plane, released horizontal)")
    p.add_argument("--animate", action="store_true", help="also write ratio2/animation.gif")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=_cmd_paper)

    p = _accept_negative_angles(
        sub.add_parser("optimize", help="rest-to-rest torque shaping: torque CSV, plots, residual-vibration report"))
    _add_model_args(p)
    p.add_argument("--goal", type=angle, nargs="+", required=True, metavar="RAD",
                   help="goal shaft angles [rad, or with a deg suffix: 90deg]")
    p.add_argument("--start", type=angle, nargs="+", metavar="RAD",
                   help="start shaft angles [rad, or with a deg suffix] (default 0)")
    p.add_argument("--duration", type=_positive_float, default=1.0, metavar="S", help="move time [s] (default 1)")
    p.add_argument("--torque-limit", type=float, nargs="+", metavar="NM", help="|tau_i| limits [N m]")
    p.add_argument("--intervals", type=_positive_int, default=None,
                   help="shooting intervals (default: the fewest that resolve the optimiser model's modes)")
    p.add_argument("--degree", type=_positive_int, default=6, help="collocation points per interval (default 6)")
    p.add_argument("--solver", default="ipopt", choices=("ipopt", "fatrop"))
    p.add_argument("--settle", type=_positive_float, default=1.0, metavar="S", help="settle window [s] (default 1)")
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.add_argument("--torque-rate-limit", type=float, nargs="+", metavar="NM_S", help="|dtau_i/dt| limits [N m/s]")
    p.add_argument("--optimizer-model", default="default",
                   choices=("default", "rigid", "modal", "no-stiffening", "full"),
                   help="model the optimiser integrates (default: the floating-frame reduction on the lowest "
                        "free-shaft modes at start and goal, see ocp.optimizer_model; rigid: rigid links and "
                        "joints; modal: flexmanip.reduce_model with 2 modes at start and goal, Galerkin)")
    p.add_argument("--no-correct", action="store_true",
                   help="--method collocation: check the move on the full model but do not correct it there")
    p.add_argument("--rest-tol", type=_positive_float, default=1e-7, metavar="M",
                   help="--method collocation: success when the full model's residual tip vibration and "
                        "end-effector error bound is below this [m] (default 1e-7); exit code 1 otherwise")
    p.add_argument("--full-optimizer-model", action="store_true", help="same as --optimizer-model full")
    p.add_argument("--method", default="collocation", choices=("collocation", "smooth"),
                   help="collocation (default): ocp.RestToRest on the optimiser model; smooth: "
                        "ocp.SmoothTrajectory, a torque-limited smooth trajectory of the rigid arm (fast, and far "
                        "less sensitive to payload error than input shaping; --optimizer-model, --intervals, "
                        "--degree and --solver unused)")
    p.add_argument("--smooth-order", type=int, default=6, choices=range(2, 9), metavar="K",
                   help="--method smooth: trajectory derivatives that vanish at both ends (2..8, default 6; "
                        "higher orders leave less vibration but need more torque and torque rate)")
    p.add_argument("--no-refine", action="store_true", help="--method smooth: skip ocp.refine on the full model")
    p.add_argument("--refine-modes", type=_positive_int, default=4, metavar="K",
                   help="full-model modes whose terminal amplitude ocp.refine removes (default 4)")
    p.add_argument("--refine-knots", type=_positive_int, default=12, metavar="K",
                   help="torque knots per joint, from the end, that ocp.refine corrects (default 12)")
    p.add_argument("--refine-tol", type=_positive_float, default=1e-8, metavar="M",
                   help="ocp.refine stops when every terminal modal tip amplitude and reach-scaled shaft error "
                        "is below this [m] (default 1e-8); the exit code is 1 if it is not reached")
    p.add_argument("--no-baselines", action="store_true", help="skip the ZVD comparison")
    p.add_argument("--out", default="optimize_results", metavar="DIR", help="output directory")
    p.set_defaults(func=_cmd_optimize)

    p = sub.add_parser("cache", help="compiled-model cache: directory, compiler, libraries (--clear to empty it)")
    p.add_argument("--clear", action="store_true", help="delete the cached libraries")
    p.set_defaults(func=_cmd_cache)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexmanip`` command.

    Parameters
    ----------
    argv : sequence of str, optional
        The arguments (default: ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.
    """
    if argv is not None and (isinstance(argv, (str, bytes)) or not isinstance(argv, (list, tuple))
                             or not all(isinstance(a, str) for a in argv)):
        raise TypeError(f"argv must be None or a list of str, got {argv!r}")
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
