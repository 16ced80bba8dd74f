"""The seams of the code base: env-core's modules form no import cycle, one SIMD home, the crates point one way,
the Python extension links none of the benchmark command's dependencies, and the old module paths of the training
backends still work for one release with one warning."""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

ROOT = Path(__file__).resolve().parent.parent
ENV_CORE = ROOT / "env-core" / "src"


def _module_graph() -> dict[str, set[str]]:
    """env-core's top-level modules and the other top-level modules each one names (``crate::x``, ``super::x``
    from a file directly under ``src/``), read from the source text."""
    graph: dict[str, set[str]] = {}
    for path in ENV_CORE.rglob("*.rs"):
        rel = path.relative_to(ENV_CORE).parts
        if rel == ("lib.rs",):
            continue
        top = rel[0].removesuffix(".rs")
        text = path.read_text(encoding="utf-8")
        text = re.sub(r"//[^\n]*", "", text)  # comments and doc comments name modules without using them
        names = set(re.findall(r"\bcrate::([a-z_]+)", text))
        if len(rel) == 1:
            names |= set(re.findall(r"\bsuper::([a-z_]+)", text))
        # `use crate::{a, b::c}` groups.
        for group in re.findall(r"\bcrate::\{([^}]*)\}", text):
            names |= set(re.findall(r"(?:^|,)\s*([a-z_]+)", group))
        graph.setdefault(top, set()).update(n for n in names if n != top)
    modules = set(graph)
    return {m: {n for n in deps if n in modules} for m, deps in graph.items()}


def _cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph[m]):
            if state.get(n) == 1:
                return [*stack[stack.index(n) :], n]
            if n not in state and (found := visit(n)):
                return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state and (found := visit(m)):
            return found
    return None


def test_env_core_modules_form_no_import_cycle() -> None:
    graph = _module_graph()
    assert {"batch", "reference", "scenario", "simd"} <= set(graph), sorted(graph)
    assert _cycle(graph) is None, f"import cycle among env-core's modules: {' -> '.join(_cycle(graph) or [])}"


def test_the_cycle_check_finds_a_cycle() -> None:
    assert _cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert _cycle({"a": {"b"}, "b": set()}) is None


def test_simd_has_one_home() -> None:
    # `SimdLevel` is defined in `simd.rs` alone, and every runtime dispatch goes through its one macro.
    defined = [p for p in ENV_CORE.rglob("*.rs") if "pub enum SimdLevel" in p.read_text(encoding="utf-8")]
    assert defined == [ENV_CORE / "simd.rs"]
    detects = [
        p.relative_to(ENV_CORE).as_posix()
        for p in ENV_CORE.rglob("*.rs")
        if "is_x86_feature_detected!" in p.read_text(encoding="utf-8")
    ]
    assert detects == ["simd.rs"]
    for p in ENV_CORE.rglob("*.rs"):
        text = p.read_text(encoding="utf-8")
        if p.name != "simd.rs":
            assert "SimdLevel::Avx512 =>" not in text, f"{p.name} matches on the level itself; use simd::dispatch!"


def _cargo() -> str:
    cargo = shutil.which("cargo")
    if cargo is None:
        pytest.skip("cargo is not installed (a wheel-only machine)")
    return cargo


def _metadata() -> dict[str, Any]:
    """``cargo metadata`` of the workspace's own packages."""
    out = subprocess.run(
        [_cargo(), "metadata", "--offline", "--locked", "--no-deps", "--format-version", "1"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return json.loads(out)  # type: ignore[no-any-return]


def test_the_python_extension_links_no_command_dependencies() -> None:
    out = subprocess.run(
        [_cargo(), "tree", "--offline", "--locked", "-e", "normal", "-p", "quadgym-py", "--prefix", "none"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    crates = {line.split()[0] for line in out.splitlines() if line.strip()}
    assert "quadgym-baselines" in crates
    assert not {"clap", "plotters", "dejavu"} & crates, sorted({"clap", "plotters", "dejavu"} & crates)
    # indicatif comes in through rerun's own `sdk` feature only.
    why = subprocess.run(
        [
            _cargo(),
            "tree",
            "--offline",
            "--locked",
            "-e",
            "normal",
            "-p",
            "quadgym-py",
            "-i",
            "indicatif",
            "--depth",
            "1",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        check=False,
    ).stdout
    assert [line.split()[-2] for line in why.splitlines()[1:]] in ([], ["rerun"]), why


def test_no_quadgym_crate_declares_the_command_dependencies_outside_its_features() -> None:
    meta = _metadata()
    for package in meta["packages"]:
        features = package["features"]
        command = set(features.get("cli", [])) | set(
            features.get("plots", []) if "plots" in features.get("cli", []) else []
        )
        for dep in package["dependencies"]:
            if dep["name"] in ("clap", "indicatif", "plotters", "dejavu") and dep["kind"] is None:
                assert dep["optional"], f"{package['name']} declares {dep['name']} as a plain dependency"
                assert f"dep:{dep['name']}" in command, package["name"]


def test_crates_point_one_way() -> None:
    order = ["quadgym-env-core", "quadgym-logs", "quadgym-baselines", "quadgym-py"]
    meta = _metadata()
    for package in meta["packages"]:
        mine = order.index(package["name"])
        for dep in package["dependencies"]:
            if dep["name"] in order and dep["kind"] is None:
                assert order.index(dep["name"]) < mine, f"{package['name']} depends on {dep['name']}"


@pytest.mark.parametrize("old", ["compare", "fast", "rllib"])
def test_an_old_module_path_warns_once_and_is_the_new_module(old: str) -> None:
    code = (
        "import warnings\n"
        "warnings.simplefilter('always')\n"
        "with warnings.catch_warnings(record=True) as caught:\n"
        "    warnings.simplefilter('always')\n"
        f"    import quadgym.{old} as a\n"
        f"    import quadgym.{old} as b\n"
        f"    import quadgym.train.{old} as new\n"
        "mine = [str(w.message) for w in caught if issubclass(w.category, DeprecationWarning)\n"
        "        and 'quadgym.train' in str(w.message)]\n"
        "assert a is b is new, (a, new)\n"
        "print(len(mine), mine[0] if mine else '')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    count, message = out.split(" ", 1)
    assert count == "1", out
    assert f"quadgym.{old} moved to quadgym.train.{old}" in message


def test_python_m_quadgym_compare_still_runs_with_a_warning() -> None:
    env = {**os.environ, "PYTHONWARNINGS": "default"}
    done = subprocess.run(
        [sys.executable, "-m", "quadgym.compare", "--version"], capture_output=True, text=True, env=env, check=False
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip().startswith("quadgym-compare "), done.stdout
    assert "quadgym.compare moved to quadgym.train.compare" in done.stderr
