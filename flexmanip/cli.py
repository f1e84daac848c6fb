"""Command line: ``flexmanip <command> ...``, the top floor over both packages.

Each command is a small function ``_cmd_<name>(args)`` registered in
:func:`build_parser`.  ``info``, ``modes``, ``simulate``, ``paper`` and
``cache`` use the model package only; ``optimize`` runs the trajectory
optimiser, the package ``ocp``, which is built on ``flexmanip``.  The command
line is the one module of ``flexmanip`` allowed to import ``ocp`` (design
notes §1): it stands above both packages, and nothing in either imports it.
Heavy imports happen inside the commands so that ``--help`` is instant.

Angles take a unit (``90deg``, ``1.57rad``, ``pi/2``); a bare number is
radians, with a warning above 2 pi.  Torques are formulas of time
(``"2*sin(4*pi*t)"``), parsed without ``eval`` (:mod:`flexmanip._cli_values`).
Every option shows its default in ``--help``; an old spelling of an option
still works and warns with the new one.
"""

from __future__ import annotations

import argparse
import math
import re
import sys
import time
import warnings
from typing import Any, Sequence

from ._cli_values import AngleError, angle, parse_angle
from .params import ManipulatorParams

__all__ = ["main", "build_parser", "angle"]

#: samples per second of ``torque.csv`` (``optimize --samples-per-second``): read linearly, the table is
#: the move to within the rest tolerance on the reference problem (the error falls as the square of the
#: sample interval; ``tests/test_cli.py`` checks the table on the full model)
TORQUE_CSV_RATE = 20000


# ----------------------------------------------------------------------------
# argparse helpers: help with defaults, deprecated spellings, angles
# ----------------------------------------------------------------------------
class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Every option's default in its help, except the unhelpful ones (None, False: said in the text)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if ("%(default)" in text or not action.option_strings or action.default in (None, False)
                or action.default is argparse.SUPPRESS):
            return text
        default = action.default
        if isinstance(default, (list, tuple)):
            return text + " (default: " + " ".join(str(d) for d in default) + ")"
        return text + " (default: %(default)s)"


def _explicit(namespace: argparse.Namespace) -> dict:
    """The options given on the command line so far: ``{dest: (option string, value)}``."""
    if "_explicit" not in vars(namespace):
        namespace._explicit = {}
    return namespace._explicit


def _record(parser: argparse.ArgumentParser, namespace: argparse.Namespace, dest: str, option: str,
            value: Any) -> None:
    seen = _explicit(namespace)
    if dest in seen and seen[dest][0] != option and seen[dest][1] != value:
        parser.error(f"{seen[dest][0]} and {option} contradict each other (give one)")
    seen[dest] = (option, value)
    setattr(namespace, dest, value)


class _Store(argparse.Action):
    """``store``, remembering that the option was given (to catch a contradicting deprecated spelling)."""

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[override]
        _record(parser, namespace, self.dest, option_string, values)


class _Deprecated(argparse.Action):
    """An old spelling: stores like the new option and warns with its name."""

    def __init__(self, option_strings, dest, *, use: str, **kwargs):  # type: ignore[no-untyped-def]
        self.use = use
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):  # type: ignore[override]
        warnings.warn(f"{option_string} is deprecated; use {self.use}", FutureWarning, stacklevel=2)
        _record(parser, namespace, self.dest, option_string, self.const if self.nargs == 0 else values)


def _angle_type(option: str):
    """argparse type of the angles of ``option`` (messages name the option)."""
    def parse(text: str) -> float:
        try:
            return parse_angle(text, option)
        except AngleError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    parse.__name__ = "angle"
    return parse


# negative angles ("-45deg", "-pi/4") are values, not options: argparse's own test only knows plain
# numbers (private attribute, present in Python 3.10-3.13; without it "--goal=-45deg" still works)
_NEGATIVE_VALUE = re.compile(r"^-\s*((\d+\.?\d*|\.\d+)([eE][-+]?\d+)?)?\s*\*?\s*(pi)?\s*(/\s*[\d.eE+-]+)?\s*"
                             r"(deg|rad)?$", re.IGNORECASE)


def _accept_negative_angles(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    if hasattr(parser, "_negative_number_matcher"):
        parser._negative_number_matcher = _NEGATIVE_VALUE
    return parser


def _say(text: str) -> None:
    """A progress line, shown at once (also when the output is a pipe)."""
    print(text, flush=True)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:  # noqa: ANN001
    print(f"flexmanip: warning: {message}", file=sys.stderr, flush=True)


# ----------------------------------------------------------------------------
# the arm
# ----------------------------------------------------------------------------
def load_params(preset: str | None, params_file: str | None, payload: bool, *,
                option: str = "--params") -> ManipulatorParams:
    """Parameters from ``--params FILE`` or from the named preset (``paper``).

    Parameters
    ----------
    preset : str or None
        ``"paper"`` (also the default).
    params_file : str or None
        A TOML file written by :meth:`ManipulatorParams.to_toml`; excludes
        ``preset`` and ``payload``.
    payload : bool
        With the preset's payload.
    option : str
        The option that named ``params_file``, for the messages.

    Returns
    -------
    ManipulatorParams
    """
    if params_file:
        if preset is not None:
            raise SystemExit(f"flexmanip: {option} and --preset contradict each other (give one)")
        if payload:
            raise SystemExit(f"flexmanip: --payload adds the preset's payload; a {option} file has its own "
                             "(give one of them)")
        try:
            return ManipulatorParams.from_toml(params_file)
        except OSError as exc:
            raise SystemExit(f"flexmanip: cannot read {option} {params_file}: {exc.strerror or exc}") from None
        except ValueError as exc:    # bad TOML syntax (tomllib.TOMLDecodeError) or invalid parameters
            raise SystemExit(f"flexmanip: {option} {params_file}: {exc}") from None
    if preset in (None, "paper"):
        return ManipulatorParams.paper(payload=payload)
    raise SystemExit(f"flexmanip: unknown --preset {preset!r}; available: paper")


def _add_model_args(p: argparse.ArgumentParser) -> None:
    p.add_argument("--preset", default=None, choices=("paper",),
                   help="parameter preset (default: paper, the Table 1 arm of Nahvi & Ahmadi)")
    p.add_argument("--params", metavar="FILE", action=_Store,
                   help="read the arm from a TOML file (ManipulatorParams.to_toml) instead of the preset "
                        "(default: the preset)")
    p.add_argument("--toml", dest="params", metavar="FILE", action=_Deprecated, use="--params")
    p.add_argument("--payload", action="store_true", help="with the preset's payload (default: none)")


def _params_of(args: argparse.Namespace) -> ManipulatorParams:
    import dataclasses

    option = _explicit(args).get("params", ("--params",))[0]
    params = load_params(args.preset, args.params, args.payload, option=option)
    if getattr(args, "no_gravity", False):
        params = dataclasses.replace(params, gravity=0.0)
    return params


def _describe_arm(args: argparse.Namespace, params: ManipulatorParams) -> str:
    name = f"arm from {args.params}" if args.params else f"{args.preset or 'paper'} arm"
    payload = "with payload" if params.payload is not None and params.payload.mass > 0 else "no payload"
    links = f"{len(params.links)} link" + ("s" if len(params.links) != 1 else "")
    return f"{name}, {links}, {payload}, gravity {params.gravity:g} m/s^2"


def _angles(values: "list[float] | None", n: int, option: str, command: str) -> list[float]:
    if values is None:
        return [0.0] * n
    if len(values) != n:
        raise SystemExit(f"flexmanip {command}: {option} needs {n} angle{'s' if n != 1 else ''} (one per joint), "
                         f"got {len(values)}")
    return list(values)


def _per_joint(values: "list[float] | None", n: int, option: str, command: str) -> "list[float] | None":
    if not values:
        return None
    if len(values) not in (1, n):
        raise SystemExit(f"flexmanip {command}: {option} needs 1 or {n} values, got {len(values)}")
    return list(values) * n if len(values) == 1 else list(values)


# ----------------------------------------------------------------------------
# commands
# ----------------------------------------------------------------------------
def _cmd_info(args: argparse.Namespace) -> int:
    from .model import FlexibleManipulator

    model = FlexibleManipulator(_params_of(args))
    print(model.summary())
    import numpy as np

    from .modal import natural_frequencies

    try:
        freqs = np.asarray(natural_frequencies(model)) / (2 * np.pi)
    except (ValueError, RuntimeError) as exc:      # e.g. no static equilibrium (a buckling arm)
        print(f"  natural frequencies not available: {exc}")
        return 0
    print("  lowest natural frequencies, motor shafts free [Hz]: " + ", ".join(f"{f:.2f}" for f in freqs[:6])
          + "  (flexmanip modes --lock-motors: shafts held)")
    return 0


def _cmd_modes(args: argparse.Namespace) -> int:
    import numpy as np

    from .model import FlexibleManipulator
    from .modal import modal_analysis

    params = _params_of(args)
    if args.elements is not None:
        params = params.with_links(n_elements=args.elements)
    if args.spin is not None and params.gravity != 0.0:
        raise SystemExit("flexmanip modes: --spin needs a horizontal plane; add --no-gravity")
    model = FlexibleManipulator(params)
    x = None
    if args.theta is not None:
        theta = _angles(args.theta, model.nu, "--theta", "modes")
        from .equilibrium import static_equilibrium

        try:
            x = static_equilibrium(model, np.asarray(theta, dtype=float)).x
        except (ValueError, RuntimeError) as exc:
            raise SystemExit(f"flexmanip modes: --theta: {exc}") from None
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)   # unstable modes are printed below
            res = modal_analysis(model, x=x, lock_motors=args.lock_motors, spin_rate=args.spin)
    except (ValueError, RuntimeError) as exc:
        raise SystemExit(f"flexmanip modes: {exc}") from None
    shafts = "locked" if args.lock_motors else "free (constant torques)"
    where = "steady spin %.3g rad/s" % args.spin if args.spin is not None else "static equilibrium"
    print(f"{model!r}: {where}, gravity {params.gravity} m/s^2, motor shafts {shafts}")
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


def _cmd_simulate(args: argparse.Namespace) -> int:
    """One simulation of the arm under torque formulas: CSV, NPZ and an overview PNG in ``--out``."""
    import os

    import numpy as np

    from ._cli_values import torque_formula
    from .model import FlexibleManipulator
    from .simulate import equilibrium_state, rest_state, simulate

    params = _params_of(args)
    t0 = time.perf_counter()
    model = FlexibleManipulator(params)
    _say(f"model: {_describe_arm(args, params)}; {model.nx} states ({time.perf_counter() - t0:.1f} s)")
    try:
        torque = torque_formula(args.torque, model.nu)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"flexmanip simulate: --torque: {exc}") from None
    theta = _angles(args.theta, model.nu, "--theta", "simulate")
    try:
        x0 = equilibrium_state(model, theta) if args.initial == "equilibrium" else rest_state(model, theta)
    except (ValueError, RuntimeError) as exc:
        raise SystemExit(f"flexmanip simulate: --initial {args.initial}: {exc}") from None
    n = max(int(math.ceil(args.duration * args.samples_per_second)), 1)
    t = np.linspace(0.0, args.duration, n + 1)
    kwargs: dict[str, Any] = {}
    if args.accuracy is not None:
        kwargs["accuracy"] = args.accuracy
    _say(f"simulating {args.duration:g} s, torque " + ", ".join(f"tau{j + 1} = {f}" for j, f in
                                                                enumerate(torque.formulas)) + " [N m]")
    shown = [0.0]

    def progress(t_reached: float, t_end: float) -> None:
        if t_reached - shown[0] >= 0.1 * t_end or t_reached >= t_end:
            shown[0] = t_reached
            _say(f"  t = {t_reached:.3g} of {t_end:g} s ({time.perf_counter() - t0:.1f} s)")

    try:
        res = simulate(model, t, torque, x0=x0, progress=None if args.quiet else progress, **kwargs)
    except (TypeError, ValueError) as exc:
        raise SystemExit(f"flexmanip simulate: {exc}") from None
    integrator = res.metadata.get("integrator", "?")
    _say(f"{res.status}: {res.message or 'done'} ({integrator}, {time.perf_counter() - t0:.1f} s)")
    try:
        os.makedirs(args.out, exist_ok=True)
        files = [res.save(os.path.join(args.out, "result.csv")), res.save(os.path.join(args.out, "result.npz"))]
        if res.t.size > 1:
            import matplotlib
            matplotlib.use("Agg")
            import matplotlib.pyplot as plt

            from .plotting import plot_overview

            fig = plot_overview(res, title=f"{_describe_arm(args, params)}; torques [N m]: " + ", ".join(
                f"tau{j + 1} = {f}" for j, f in enumerate(torque.formulas)))
            png = os.path.join(args.out, "overview.png")
            fig.savefig(png, dpi=110)
            plt.close(fig)
            files.append(png)
    except OSError as exc:
        raise SystemExit(f"flexmanip simulate: cannot write to --out {args.out}: {exc}") from None
    if res.t.size:
        tips = np.abs(res.tip_deflection).max(axis=0)
        _say("peak tip deflection [mm]: " + ", ".join(f"{1e3 * v:.4g}" for v in tips))
    _say(f"wrote {', '.join(os.path.basename(str(f)) for f in files)} to {args.out}")
    return 0 if res.success else 1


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


def _limit(text: str) -> float:
    """argparse type: a limit > 0 (``inf`` for none)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0 (inf for none), got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be a number > 0 (inf for none), got {text}")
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



def _fmt_angles(values: Sequence[float]) -> str:
    return "(" + ", ".join(f"{math.degrees(v):.4g}deg" for v in values) + ")"


def _write_torque_csv(path: str, sol: Any, rates: bool, samples_per_second: int) -> None:
    """``torque.csv``, ``t [s], tau1 [N m], ...``: a table that is the move when read linearly.

    A torque linear between the nodes is written at the nodes; a C1 torque (cubic Hermite between the
    nodes) is sampled at ``samples_per_second`` and at the nodes, or with ``rates`` written at the nodes
    with its rates ``dtau [N m/s]`` (the exact profile, for a reader that interpolates the cubic).
    """
    import numpy as np

    n = sol.torque.shape[1]
    head = ["t [s]"] + [f"tau{i + 1} [N m]" for i in range(n)]
    if sol.torque_rate is None:
        data = np.column_stack([sol.t, sol.torque])
    elif rates:
        head += [f"dtau{i + 1} [N m/s]" for i in range(n)]
        data = np.column_stack([sol.t, sol.torque, sol.torque_rate])
    else:
        k = max(int(math.ceil(sol.duration * samples_per_second)), 1)
        grid, nodes = np.linspace(sol.t[0], sol.t[-1], k + 1), np.asarray(sol.t, dtype=float)
        i = np.clip(np.searchsorted(nodes, grid), 1, nodes.size - 1)
        near = np.minimum(np.abs(grid - nodes[i - 1]), np.abs(grid - nodes[i])) < 1e-9 * max(sol.duration, 1.0)
        t = np.union1d(grid[~near], nodes)              # every node a row, no two rows closer than 1e-9 s
        data = np.column_stack([t, np.asarray(sol.profile.sample(t))])
    np.savetxt(path, data + 0.0, delimiter=",", header=",".join(head), comments="", fmt="%.12g")


def _cmd_optimize(args: argparse.Namespace) -> int:
    """Rest-to-rest torque shaping (the ``ocp`` package): CSV, plots, residual-vibration report."""
    import os

    t0 = time.perf_counter()

    def say(text: str) -> None:
        _say(f"[{time.perf_counter() - t0:5.1f} s] {text}")
        lines.append(text)

    lines: list[str] = []
    params = _params_of(args)
    n = len(params.links)
    start = _angles(args.start, n, "--start", "optimize")
    goal = _angles(args.goal, n, "--goal", "optimize")
    limits = _per_joint(args.torque_limit, n, "--torque-limit", "optimize") or [math.inf] * n
    rate = _per_joint(args.torque_rate_limit, n, "--torque-rate-limit", "optimize")
    kind = args.optimizer_model or "default"
    smooth = args.method == "smooth"
    say(f"{_describe_arm(args, params)}: {_fmt_angles(start)} -> {_fmt_angles(goal)} in {args.duration:g} s, "
        f"|tau| <= ({', '.join(f'{v:g}' for v in limits)}) N m")

    import numpy as np

    import ocp  # the optimiser package, built on flexmanip: only the command line imports it

    from .model import FlexibleManipulator

    model = FlexibleManipulator(params)
    say(f"full model: {model.nx} states")
    try:
        if smooth:
            prob = ocp.RestToRest(model, start, goal, args.duration, torque_limit=limits, torque_rate_limit=rate,
                                  method=ocp.SmoothTrajectory(order=args.smooth_order))
            say(f"solving: rigid arm, smooth trajectory of order {args.smooth_order} (ipopt)")
            first = prob.solve(correction=ocp.FullModelCorrection(max_rounds=0))
        else:
            prob = ocp.RestToRest(model, start, goal, args.duration, intervals=args.intervals,
                                  torque_limit=limits, torque_rate_limit=rate,
                                  optimizer_model=_optimizer_model(kind, model, params, start, goal),
                                  degree=args.degree)
            solver_name = args.solver or "the method's default solver"
            say(f"solving: collocation on the {kind} optimiser model ({solver_name}), then the full-model "
                f"check{'' if args.no_correct else ' and corrections'}")
            correction = ocp.FullModelCorrection(rest_tolerance=args.rest_tolerance,
                                                 **({"max_rounds": 0} if args.no_correct else {}))
            first = prob.solve(args.solver, correction=correction)
    except (TypeError, ValueError) as exc:     # limits, angles, duration, order out of range
        raise SystemExit(f"flexmanip optimize: {exc}") from None
    models = ", ".join(f"{np.shape(x)[-1]} states" for x in first.x_models) or "none"
    say(f"optimiser model(s): {models}; NLP built in {first.build_time:.2f} s")
    say(f"solve: {first.solver} {first.optimizer_status or first.status}, {first.iterations} iterations, "
        f"{first.optimizer_time:.2f} s in the solver, violated: {', '.join(first.violated) or 'none'}")
    for k, r in enumerate(first.residual_history):
        say(("full-model check of the first move" if k == 0 else f"correction {k}") + f": residual {r:.2e} m")
    say(f"full model: {first.message} ({first.wall_time:.2f} s in solve)")
    sol = first
    if smooth and not args.no_refine:
        # the smooth move misses the goal slightly (a rigid-arm design): slow sines correct that
        sol = ocp.refine(prob, first, n_modes=args.refine_modes, n_basis=args.refine_knots, n_smooth=3,
                         iterations=10, tol=args.refine_tolerance)
        say(f"refine on the full model: {sol.status}, largest terminal residual row per run "
            f"{', '.join(f'{a:.2e}' for a in sol.refine_history)} m, {sol.refine_time:.2f} s, "
            f"violated: {', '.join(sol.violated) or 'none'}")
    try:
        os.makedirs(args.out, exist_ok=True)
        _write_torque_csv(os.path.join(args.out, "torque.csv"), sol, args.torque_rates, args.samples_per_second)
    except OSError as exc:
        raise SystemExit(f"flexmanip optimize: cannot write to --out {args.out}: {exc}") from None
    # the same judge for every move (ocp.residual_vibration, its defaults), so that the ratios compare alike
    moves = {"optimised": sol.profile, "unshaped": ocp.unshaped_move(model, start, goal, args.duration)}
    if not args.no_baselines:
        moves["zvd"] = ocp.shaped_move(model, start, goal, args.duration, shaper="zvd")
    results = {}
    for name, prof in moves.items():
        r = ocp.residual_vibration(model, prof, args.duration, settle=args.settle, goal=goal)
        results[name] = r
        say(f"{name:9s} " + r.summary())
    with open(os.path.join(args.out, "report.txt"), "w") as fh:
        fh.write("\n".join(lines) + "\n")
    try:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        from ocp.plotting import compare_moves
        fig = compare_moves(results, goal=goal, reference="unshaped", torque_limit=limits)
        fig.savefig(os.path.join(args.out, "optimize.png"), dpi=110)
        plt.close(fig)
        if sol.x is not None:
            axes = sol.plot(torque_limit=limits, model=model)
            axes[0].figure.savefig(os.path.join(args.out, "solution.png"), dpi=110)
            plt.close(axes[0].figure)
    except ImportError:  # pragma: no cover - matplotlib is a dependency
        pass
    say(f"wrote torque.csv, report.txt, optimize.png{', solution.png' if sol.x is not None else ''} "
        f"to {args.out}")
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


def _subparser(sub: Any, name: str, help: str, description: str | None = None) -> argparse.ArgumentParser:
    return _accept_negative_angles(sub.add_parser(name, help=help, description=description or help,
                                                  formatter_class=_HelpFormatter))


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every command.

    Returns
    -------
    argparse.ArgumentParser
    """
    parser = argparse.ArgumentParser(
        prog="flexmanip", formatter_class=_HelpFormatter,
        description="Flexible robot manipulators: simulation, modes, torque shaping. Angles take a unit: "
        "90deg, 1.57rad or pi/2 (a bare number is radians).")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = _subparser(sub, "info", "print the model summary (coordinates, sizes, lowest natural frequencies)")
    _add_model_args(p)
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.set_defaults(func=_cmd_info)

    p = _subparser(sub, "modes", "natural frequencies [Hz] and kinetic-energy shares of the modes")
    _add_model_args(p)
    p.add_argument("--n", type=_positive_int, default=10, help="number of modes printed")
    p.add_argument("--lock-motors", action="store_true", help="hold the motor shafts (default: free)")
    p.add_argument("--elements", type=_non_negative_int, metavar="N",
                   help="elements per link (default: from the parameters)")
    p.add_argument("--theta", type=_angle_type("--theta"), nargs="+", metavar="ANGLE",
                   help="shaft angles of the equilibrium, one per joint (90deg, 1.57rad, pi/2; default 0)")
    p.add_argument("--spin", type=_finite_float, metavar="RAD_S",
                   help="joint 1 spinning at this rate [rad/s], rotating frame (needs --no-gravity; default: none)")
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.set_defaults(func=_cmd_modes)

    p = _subparser(sub, "simulate", "simulate the arm under joint torques: result.csv, result.npz, overview.png",
                   "Simulate the arm under joint torques written as formulas of t [s] and write result.csv, "
                   "result.npz (flexmanip.SimulationResult.load reads both) and overview.png.")
    _add_model_args(p)
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.add_argument("--torque", nargs="+", default=["0"], metavar="FORMULA",
                   help="joint torques [N m], one formula of t [s] per joint or one for all: numbers, t, pi, "
                        "+ - * / **, sin cos tanh exp sqrt abs step, e.g. '2*sin(4*pi*t)' 'sin(4*pi*t)'")
    p.add_argument("--duration", type=_positive_float, default=1.0, metavar="S", help="simulated time [s]")
    p.add_argument("--accuracy", type=_positive_float, default=None, metavar="REL",
                   help="wanted relative tip-deflection error; the package picks the integrator "
                        "(default: flexmanip.simulate's)")
    p.add_argument("--theta", type=_angle_type("--theta"), nargs="+", metavar="ANGLE",
                   help="initial shaft angles, one per joint (90deg, 1.57rad, pi/2; default 0)")
    p.add_argument("--initial", choices=("rest", "equilibrium"), default="rest",
                   help="rest: undeformed and at rest (released); equilibrium: the static deflection under "
                        "gravity with the shafts held")
    p.add_argument("--samples-per-second", type=_positive_int, default=1000, metavar="N",
                   help="output samples per simulated second")
    p.add_argument("--out", default="simulate_results", metavar="DIR", help="output directory")
    p.add_argument("--quiet", action="store_true", help="no progress lines during the integration")
    p.set_defaults(func=_cmd_simulate)

    p = _subparser(sub, "paper", "reproduce the Nahvi & Ahmadi study: figures (PNG), data (CSV), findings")
    p.add_argument("--out", default="paper_results", metavar="DIR", help="output directory")
    p.add_argument("--duration", type=_positive_float, default=2.0, metavar="S", help="simulated time per case [s]")
    p.add_argument("--configuration", default="hanging",
                   choices=("hanging", "horizontal-plane", "horizontal-release"),
                   help="hanging: vertical plane, released hanging; horizontal-plane: no gravity; "
                        "horizontal-release: vertical plane, released horizontal")
    p.add_argument("--animate", action="store_true", help="also write ratio2/animation.gif")
    p.add_argument("--quiet", action="store_true", help="no progress messages")
    p.set_defaults(func=_cmd_paper)

    p = _subparser(sub, "optimize", "rest-to-rest torque shaping: torque CSV, plots, residual-vibration report",
                   "Rest-to-rest torque shaping (the ocp package): the move that leaves the full model at rest "
                   "at the goal, compared with the unshaped and ZVD-shaped moves on the same judge.")
    _add_model_args(p)
    p.add_argument("--goal", type=_angle_type("--goal"), nargs="+", required=True, metavar="ANGLE",
                   help="goal shaft angles, one per joint (90deg, 1.57rad, pi/2)")
    p.add_argument("--start", type=_angle_type("--start"), nargs="+", metavar="ANGLE",
                   help="start shaft angles, one per joint (default 0)")
    p.add_argument("--duration", type=_positive_float, default=1.0, metavar="S", help="move time [s]")
    p.add_argument("--torque-limit", type=_limit, nargs="+", metavar="NM",
                   help="|tau_i| limits [N m], one per joint or one for all (default: none)")
    p.add_argument("--torque-rate-limit", type=_limit, nargs="+", metavar="NM_S",
                   help="|dtau_i/dt| limits [N m/s], one per joint or one for all (default: none)")
    p.add_argument("--no-gravity", action="store_true", help="horizontal plane (gravity 0)")
    p.add_argument("--method", default="collocation", choices=("collocation", "smooth"),
                   help="collocation: ocp.Collocation, multiple shooting on the optimiser model; smooth: "
                        "ocp.SmoothTrajectory, a torque-limited smooth trajectory of the rigid arm, refined on "
                        "the full model (--optimizer-model, --intervals, --degree and --solver unused)")
    p.add_argument("--solver", default=None, choices=("ipopt", "fatrop"),
                   help="NLP solver of --method collocation: ipopt (sparse interior point, MUMPS) or fatrop "
                        "(structure-exploiting interior point); default: the method's choice (fatrop on large "
                        "fixed-time problems with compiled stage functions, else ipopt)")
    p.add_argument("--optimizer-model", default=None, action=_Store,
                   choices=("default", "rigid", "modal", "no-stiffening", "full"),
                   help="model the optimiser integrates: default, the floating-frame reduction on the lowest "
                        "free-shaft modes at start and goal (ocp.optimizer_model); rigid: rigid links and joints; "
                        "modal: flexmanip.reduce_model with 2 modes at start and goal; no-stiffening; full: the "
                        "full model (default: default)")
    p.add_argument("--full-optimizer-model", dest="optimizer_model", nargs=0, const="full", action=_Deprecated,
                   use="--optimizer-model full")
    p.add_argument("--intervals", type=_positive_int, default=None,
                   help="shooting intervals (default: the fewest that resolve the optimiser model's modes)")
    p.add_argument("--degree", type=_positive_int, default=6, help="collocation points per interval")
    p.add_argument("--rest-tolerance", type=_positive_float, default=1e-7, metavar="M", action=_Store,
                   help="success when the full model's residual tip vibration and end-effector error bound is "
                        "below this [m]; exit code 1 otherwise (ocp.FullModelCorrection.rest_tolerance)")
    p.add_argument("--rest-tol", dest="rest_tolerance", type=_positive_float, metavar="M", action=_Deprecated,
                   use="--rest-tolerance")
    p.add_argument("--no-correct", action="store_true",
                   help="check the move on the full model but do not correct it there")
    p.add_argument("--smooth-order", type=int, default=6, choices=range(2, 9), metavar="K",
                   help="--method smooth: trajectory derivatives that vanish at both ends (2..8; higher orders "
                        "leave less vibration but need more torque and torque rate)")
    p.add_argument("--no-refine", action="store_true", help="--method smooth: skip ocp.refine on the full model")
    p.add_argument("--refine-modes", type=_positive_int, default=4, metavar="K",
                   help="--method smooth: full-model modes whose terminal amplitude ocp.refine removes")
    p.add_argument("--refine-knots", type=_positive_int, default=12, metavar="K",
                   help="--method smooth: torque knots per joint, from the end, that ocp.refine corrects")
    p.add_argument("--refine-tolerance", type=_positive_float, default=1e-8, metavar="M", action=_Store,
                   help="--method smooth: ocp.refine stops when every terminal modal tip amplitude and "
                        "reach-scaled shaft error is below this [m]; the exit code is 1 if it is not reached")
    p.add_argument("--refine-tol", dest="refine_tolerance", type=_positive_float, metavar="M", action=_Deprecated,
                   use="--refine-tolerance")
    p.add_argument("--settle", type=_positive_float, default=1.0, metavar="S",
                   help="settle window after the move in which the moves are compared [s]")
    p.add_argument("--no-baselines", action="store_true", help="skip the ZVD comparison (the unshaped move stays)")
    p.add_argument("--torque-rates", action="store_true",
                   help="torque.csv holds the nodes with their rates dtau [N m/s] (the exact cubic Hermite "
                        "profile) instead of the torque sampled at --samples-per-second")
    p.add_argument("--samples-per-second", type=_positive_int, default=TORQUE_CSV_RATE, metavar="N",
                   help="torque.csv samples per second of a C1 torque (read linearly, the default rate keeps "
                        "the reference move at rest within the default --rest-tolerance)")
    p.add_argument("--out", default="optimize_results", metavar="DIR", help="output directory")
    p.set_defaults(func=_cmd_optimize)

    p = _subparser(sub, "cache", "compiled-model cache: directory, compiler, libraries (--clear to empty it)")
    p.add_argument("--clear", action="store_true", help="delete the cached libraries")
    p.set_defaults(func=_cmd_cache)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexmanip`` command.

    Warnings (an angle read as radians, a deprecated option) are printed as
    ``flexmanip: warning: ...`` lines on stderr.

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
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        warnings.showwarning = _show_warning
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
