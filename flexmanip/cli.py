"""Command line: ``flexmanip <command> ...``.

Each command is a small function ``_cmd_<name>(args)`` registered in
:func:`build_parser`; heavy imports happen inside the command so that
``flexmanip --help`` is instant.
"""

from __future__ import annotations

import argparse
import sys
from typing import Sequence

from .params import ManipulatorParams

__all__ = ["main", "build_parser"]


def load_params(preset: str | None, toml: str | None, payload: bool) -> ManipulatorParams:
    """Parameters from ``--toml FILE`` or from the named preset (``paper``)."""
    if toml:
        return ManipulatorParams.from_toml(toml)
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

    freqs = np.asarray(natural_frequencies(model)) / (2 * np.pi)
    print("  lowest natural frequencies [Hz]: " + ", ".join(f"{f:.2f}" for f in freqs[:6]))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every command."""
    parser = argparse.ArgumentParser(
        prog="flexmanip", description="Flexible robot manipulators: simulation, modes, torque shaping."
    )
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("info", help="print the model summary (coordinates, sizes, lowest frequencies)")
    _add_model_args(p)
    p.set_defaults(func=_cmd_info)

    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``flexmanip`` command."""
    args = build_parser().parse_args(argv)
    return int(args.func(args) or 0)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
