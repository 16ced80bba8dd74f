"""Optional integrations are optional for the suite too: without stable-baselines3 only its own tests skip."""

from __future__ import annotations

import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).parents[1]


def test_the_native_vector_tests_do_not_skip_without_sb3(tmp_path: pathlib.Path) -> None:
    # A `stable_baselines3` that cannot be imported, first on the path: as on a machine without the extra.
    blocked = tmp_path / "stable_baselines3"
    blocked.mkdir()
    (blocked / "__init__.py").write_text(
        "raise ModuleNotFoundError('No module named stable_baselines3 (blocked here)', name='stable_baselines3')\n"
    )
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(tmp_path), str(ROOT)])}
    done = subprocess.run(
        [
            *(sys.executable, "-m", "pytest", "-c", "py-bindings/pyproject.toml", "--rootdir", ".", "--co", "-q"),
            *("-p", "no:cacheprovider", "tests/test_vector.py", "tests/test_sb3.py"),
        ],
        cwd=ROOT,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    collected = [line for line in done.stdout.splitlines() if "::" in line]
    assert any(line.startswith("tests/test_vector.py::") for line in collected), done.stdout + done.stderr
    assert not any(line.startswith("tests/test_sb3.py::") for line in collected), done.stdout
    assert "SKIPPED [1] tests/test_sb3.py" in done.stdout, done.stdout
