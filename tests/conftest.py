"""Make the analytic references in tests/references.py importable; shared fixtures; slow notebooks.

The notebooks run as tests too (nbmake, pyproject.toml).  Those that are long studies are marked
slow here (a notebook cannot carry a pytest mark); ``python -m pytest -m slow`` runs them, and the
docs build executes every notebook anyway.
"""

import dataclasses
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

#: notebooks (by file name) that run as slow tests: closed-loop studies with many MPC runs
SLOW_NOTEBOOKS = {"04_closed_loop.ipynb"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if Path(str(item.fspath)).name in SLOW_NOTEBOOKS:
            item.add_marker(pytest.mark.slow)


@pytest.fixture(scope="session")
def one_link_arm():
    """The paper arm cut to one flexible link (two elements), rigid joint, payload, horizontal plane.

    The small arm of the ocp tests (tests/test_ocp.py, test_refine.py, test_smooth.py): 10 states,
    first flexible mode ~50 Hz.
    """
    import flexmanip as fm

    p = fm.ManipulatorParams.paper(payload=True)
    p = dataclasses.replace(p, links=p.links[:1], joints=p.joints[:1], gravity=0.0).with_joints(stiffness=math.inf)
    return fm.FlexibleManipulator(p)


@pytest.fixture(scope="session")
def one_link_move(one_link_arm):
    """The default optimised move of the small arm, 0 -> 1 rad in 0.5 s, |tau| <= 20 N m (the MPC tests' plan)."""
    import ocp

    sol = ocp.RestToRest(one_link_arm, [0.0], [1.0], 0.5, torque_limit=20.0).solve()
    assert sol.success, sol.message
    return sol


@pytest.fixture(scope="session")
def heavy_one_link_arm(one_link_arm):
    """The small arm with a 1.3x payload: the off-nominal plant of the closed-loop tests."""
    import flexmanip as fm

    p = one_link_arm.params
    return fm.FlexibleManipulator(dataclasses.replace(p, payload=dataclasses.replace(p.payload,
                                                                                      mass=1.3 * p.payload.mass)))
