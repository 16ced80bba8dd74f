"""The Python blocks of the README and of every docs page run as tests, so they cannot rot.

Each page's blocks run in order in one namespace, in a folder holding ``runs/paper/`` as ``make paper`` leaves it.
The Rust blocks of ``docs/rust.md`` compile and run as env-core doctests (``cargo test``).
"""

from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]


def _python_blocks(page: pathlib.Path) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", page.read_text(), re.DOTALL | re.MULTILINE)


def test_the_readme_and_the_guides_hold_python_blocks() -> None:
    pages = {p.name for p in PAGES if _python_blocks(p)}
    assert {"README.md", "getting-started.md", "vector-envs.md", "logs.md", "ray.md"} <= pages, pages


@pytest.mark.parametrize("page", [p for p in PAGES if _python_blocks(p)], ids=lambda p: p.name)
def test_python_blocks_run(page: pathlib.Path, paper_run, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    monkeypatch.chdir(paper_run[0])
    namespace: dict[str, object] = {}
    for i, block in enumerate(_python_blocks(page)):
        exec(compile(block, f"{page.name} (block {i + 1})", "exec"), namespace)
