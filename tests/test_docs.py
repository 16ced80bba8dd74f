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
        if NOT_RUN.search(block.splitlines()[0]):
            continue  # its twin runs in test_shell_commands_and_twins_run
        exec(compile(block, f"{page.name} (block {i + 1})", "exec"), namespace)


# Shell blocks. A command runs as written, unless it carries the visible marker `[not run here: REASON]`; then it
# names its small-budget twin, `[tested as: COMMAND]`, which runs here, or `[tested by: FILE[::NAME]]`, the test
# that covers it (checked to exist).
NOT_RUN = re.compile(r"\[not run here: ([^\]]+)\]")
TESTED_AS = re.compile(r"\[tested as: ([^\]]+)\]")
TESTED_BY = re.compile(r"\[tested by: ([^\]]+)\]")


def _shell_commands(page: pathlib.Path) -> list[str]:
    """The commands of the page's ``bash`` blocks, each with its continuation lines and indented comment lines
    (a comment at column 0 stands alone and is skipped)."""
    commands: list[str] = []
    for block in re.findall(r"^```bash\n(.*?)^```", page.read_text(), re.DOTALL | re.MULTILINE):
        continued = False
        for line in block.splitlines():
            if not line.strip() or line.startswith("#"):
                continued = False
                continue
            if continued or (line[0].isspace() and line.lstrip().startswith("#") and commands):
                commands[-1] += "\n" + line
            else:
                commands.append(line)
            code = line.split("#", 1)[0]
            continued = code.rstrip().endswith("\\")
    return commands


def _shell_cases() -> list[tuple[str, str]]:
    return [(p.name, c) for p in PAGES for c in _shell_commands(p)]


def test_the_guides_hold_shell_commands_and_every_marker_names_its_twin() -> None:
    cases = _shell_cases()
    assert len(cases) >= 10, cases
    for page, command in cases:
        if NOT_RUN.search(command):
            twins = TESTED_AS.findall(command) + TESTED_BY.findall(command)
            assert len(twins) == 1, f"{page}: `{command}` is not run here and must name one twin"
        for covered in TESTED_BY.findall(command):
            path, _, name = covered.partition("::")
            target = ROOT / path
            assert target.is_file(), f"{page}: {covered} does not exist"
            assert not name or name in target.read_text(), f"{page}: {covered} does not exist"


def _twin_cases() -> list[tuple[str, str]]:
    out = []
    for page, command in _shell_cases():
        if NOT_RUN.search(command):
            out.extend((page, twin) for twin in TESTED_AS.findall(command))
        else:
            out.append((page, command))
    for page in PAGES:
        for block in _python_blocks(page):
            first = block.splitlines()[0]
            if NOT_RUN.search(first):
                out.extend((page.name, twin) for twin in TESTED_AS.findall(first))
    return out


@pytest.mark.parametrize(("page", "command"), _twin_cases(), ids=[f"{p}:{c[:40]}" for p, c in _twin_cases()])
def test_shell_commands_and_twins_run(page: str, command: str, paper_run, tmp_path, monkeypatch) -> None:  # type: ignore[no-untyped-def]
    import os
    import subprocess
    import sys

    if "--backend rllib" in command:
        pytest.importorskip("ray")
    if "--backend fast" in command:
        pytest.importorskip("skrl")
    if "quadgym-compare" in command and "--backend" not in command:
        pytest.importorskip("stable_baselines3")
    env = dict(os.environ)
    env["PATH"] = f"{pathlib.Path(sys.executable).parent}{os.pathsep}{env['PATH']}"
    env["MINARI_DATASETS_PATH"] = str(tmp_path / "minari")
    command = command.replace("py-bindings/", f"{ROOT}/py-bindings/")
    done = subprocess.run(
        ["bash", "-c", command], cwd=paper_run[0], env=env, capture_output=True, text=True, timeout=600
    )
    assert done.returncode == 0, f"{page}: `{command}` failed:\n{done.stdout[-2000:]}\n{done.stderr[-4000:]}"
