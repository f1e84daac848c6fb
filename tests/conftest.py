"""Make the analytic references in tests/references.py importable; shared fixtures."""

import dataclasses
import math
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))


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
