"""Every public name of the package has a docstring (the API reference is generated from them)."""

from __future__ import annotations

import importlib
import inspect

MODULES = [
    "quadgym",
    "quadgym.envs",
    "quadgym.vector",
    "quadgym.sb3",
    "quadgym.experts",
    "quadgym.wrappers",
    "quadgym.logs",
    "quadgym.errors",
    "quadgym.demonstrations",
    "quadgym.train",
    "quadgym.train.compare",
    "quadgym.train.fast",
    "quadgym.train.native",
    "quadgym.train.rllib",
    "quadgym.train.stats",
    "quadgym.train.saved",
    "quadgym.evaluation",
    "quadgym.multi",
    "quadgym.multi.sb3",
    "quadgym.multi.rllib",
]


def _public(module):  # type: ignore[no-untyped-def]
    names = getattr(module, "__all__", None) or [n for n in vars(module) if not n.startswith("_")]
    for name in names:
        obj = getattr(module, name)
        if inspect.ismodule(obj):
            continue
        home = getattr(obj, "__module__", module.__name__)
        if (inspect.isclass(obj) or inspect.isfunction(obj)) and home == module.__name__:
            yield f"{module.__name__}.{name}", obj


def test_every_public_name_has_a_docstring() -> None:
    missing = []
    for module_name in MODULES:
        module = importlib.import_module(module_name)
        if not (module.__doc__ or "").strip():
            missing.append(module_name)
        for qualname, obj in _public(module):
            if not (inspect.getdoc(obj) or "").strip():
                missing.append(qualname)
            if inspect.isclass(obj):
                for attr, member in vars(obj).items():
                    if attr.startswith("_"):
                        continue
                    target = member.fget if isinstance(member, property) else member
                    is_method = inspect.isfunction(target) or isinstance(member, property)
                    if is_method and not (target.__doc__ or "").strip():
                        missing.append(f"{qualname}.{attr}")
    assert not missing, f"public names without a docstring: {missing}"
