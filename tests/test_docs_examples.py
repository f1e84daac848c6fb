"""The code blocks of the README and the user-guide pages run (docs/getting_started.md, docs/guide/*.md).

Each page's ``python`` blocks are executed in order in one namespace, in a
temporary directory (they write small files).  Pages that optimise moves or
run parameter studies are marked slow (``python -m pytest -m slow`` runs them).
"""

import re
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["docs/getting_started.md", "docs/guide/modelling.md", "docs/guide/simulation.md", "docs/guide/modal.md",
         pytest.param("README.md", marks=pytest.mark.slow),                      # an optimised move and a servo
         pytest.param("docs/guide/torque_shaping.md", marks=pytest.mark.slow),   # optimised moves
         pytest.param("docs/guide/sweeps.md", marks=pytest.mark.slow),           # 6 paper-arm runs on a pool
         pytest.param("docs/guide/closed_loop.md", marks=pytest.mark.slow)]      # optimised move, servo, MPC


def _blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.M | re.S)


@pytest.mark.parametrize("page", PAGES)
def test_guide_code_runs(page, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    matplotlib.use("Agg")
    blocks = _blocks(ROOT / page)
    assert blocks, f"{page} has no python code blocks"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, code in enumerate(blocks):
        try:
            exec(compile(code, f"{page}, block {k + 1}", "exec"), namespace)
        except Exception as exc:   # noqa: BLE001 - say which block failed
            pytest.fail(f"{page}, python block {k + 1} raised {type(exc).__name__}: {exc}\n{code}")
    plt.close("all")
