"""The code blocks of the user-guide pages run (docs/getting_started.md, docs/guide/*.md).

Each page's ``python`` blocks are executed in order in one namespace, in a
temporary directory (they write small files).  The torque-shaping page is left
out: its optimiser runs take minutes (notebook 03 covers the same calls); the
sweeps and closed-loop pages are marked slow (``python -m pytest -m slow`` runs them).
"""

import re
from pathlib import Path

import matplotlib
import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = ["getting_started.md", "guide/modelling.md", "guide/simulation.md", "guide/modal.md",
         pytest.param("guide/sweeps.md", marks=pytest.mark.slow),   # 6 paper-arm runs on a pool: ~30 s
         pytest.param("guide/closed_loop.md", marks=pytest.mark.slow)]   # an optimised move, servo and MPC runs


def _blocks(page: Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), flags=re.M | re.S)


@pytest.mark.parametrize("page", PAGES)
def test_guide_code_runs(page, tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    matplotlib.use("Agg")
    blocks = _blocks(ROOT / "docs" / page)
    assert blocks, f"docs/{page} has no python code blocks"
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, code in enumerate(blocks):
        try:
            exec(compile(code, f"docs/{page}, block {k + 1}", "exec"), namespace)
        except Exception as exc:   # noqa: BLE001 - say which block failed
            pytest.fail(f"docs/{page}, python block {k + 1} raised {type(exc).__name__}: {exc}\n{code}")
    plt.close("all")
