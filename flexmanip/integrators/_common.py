"""What every integrator of the package shares: the blow-up test on the computed states."""

from __future__ import annotations

import numpy as np

from ..model import FlexibleManipulator

__all__ = ["bound_checker"]


def bound_checker(model: FlexibleManipulator, max_state: float, max_deflection: float,
                   w_index: list[int] | None = None, lengths: list[float] | None = None):
    """Function ``X -> None or (first bad row, why)`` for the blow-up test."""
    if w_index is None:
        w_index, lengths = [], []
        for link, idx in zip(model.params.links, model.elastic_indices):
            for j in idx[0::2]:                    # nodal deflections w (slopes are the odd ones)
                w_index.append(j)
                lengths.append(link.length)
    w_index_arr = np.asarray(w_index, dtype=int)
    limit = max_deflection * np.asarray(lengths, dtype=float)

    def check(X: np.ndarray):
        finite = np.all(np.isfinite(X), axis=1)
        big = np.max(np.abs(np.where(np.isfinite(X), X, 0.0)), axis=1) > max_state
        defl = (np.any(np.abs(X[:, w_index_arr]) > limit, axis=1) if w_index_arr.size
                else np.zeros(X.shape[0], dtype=bool))
        bad = ~finite | big | defl
        if not np.any(bad):
            return None
        k = int(np.argmax(bad))
        if not finite[k]:
            why = "the state became NaN/Inf (blow-up)"
        elif big[k]:
            why = f"|x| exceeded max_state = {max_state:g} (blow-up)"
        else:
            why = f"a nodal deflection exceeded max_deflection = {max_deflection:g} link lengths (blow-up)"
        return k, why

    return check
