"""The integrators of the arm, in one place: SUNDIALS (CVODES, IDAS), Radau IIA in C, and the choice.

:func:`~flexmanip.simulate`, :func:`~flexmanip.simulate_motion`,
:func:`~flexmanip.simulate_closed_loop` and the optimiser's full-model check
ask :func:`choose` which integrator runs and with which tolerances, from the
accuracy the user wants (:mod:`.selection`).  A new integrator is a module
here with a driver like :func:`.radau.simulate_torque`, an entry in
:data:`~.selection.INTEGRATORS` and its measured row in
:data:`~.selection.DELIVERED` (``benchmarks/work_precision.py``).

* :mod:`.radau`: Radau IIA(5), step loop in C, the default where it compiles;
* :mod:`.sundials`: CVODES (explicit ODE) and IDAS (implicit DAE) through CasADi;
* :mod:`.exponential`: exponential Rosenbrock–Euler for an arm near rest under held
  torques (the judge's settle window, ``ocp.evaluation.simulate_move``);
* :mod:`.selection`: ``accuracy`` -> integrator and tolerances, the fall-back.
"""

from .selection import (ACCURACY_RANGE, DEFAULT_ACCURACY, DELIVERED, INTEGRATORS, Choice, choose,
                        radau_blocker, tolerances)

__all__ = ["ACCURACY_RANGE", "DEFAULT_ACCURACY", "DELIVERED", "INTEGRATORS", "Choice", "choose",
           "radau_blocker", "tolerances"]
