"""The README's Python quickstart is run as a test, so it cannot rot."""

from __future__ import annotations

import pathlib
import re


def test_readme_quickstart_runs(paper_run, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    readme = (pathlib.Path(__file__).parents[1] / "README.md").read_text()
    # The blocks run where `runs/paper/` exists as `make paper` leaves it.
    monkeypatch.chdir(paper_run[0])
    blocks = re.findall(r"```python\n(.*?)```", readme, re.DOTALL)
    assert blocks, "the README must contain a ```python quickstart"
    for block in blocks:
        exec(compile(block, "README.md", "exec"), {})
