"""Optional dependencies, imported on demand with a message that names the extra."""

from __future__ import annotations

from typing import Any


def require_pandas(feature: str) -> Any:
    """The ``pandas`` module, or an ImportError that says how to install it.

    Parameters
    ----------
    feature : str
        What needs pandas, for the message (e.g. ``"SimulationResult.to_pandas()"``).
    """
    try:
        import pandas
    except ImportError as exc:
        raise ImportError(f"{feature} needs pandas, an optional dependency of flexmanip: "
                          f'pip install "flexmanip[pandas]" (or pip install pandas)') from exc
    return pandas
