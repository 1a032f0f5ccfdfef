"""The public API is documented: every name a module exports in ``__all__`` has a docstring,
and every parameter of an exported function, method or class constructor is described in it
(numpydoc style, as python-control's ``docstrings_test.py`` checks)."""

from __future__ import annotations

import importlib
import inspect
import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
PACKAGES = {"orchestrator": "quadcosim.orchestrator",
            "interop": "quadcosim.interop", "paper": "quadcosim.paper",
            "analysis": "quadcosim.analysis", "campaigns": "quadcosim.campaigns",
            "fmus": "quadcosim.fmus", "src/quadcosim": "quadcosim"}
#: Modules not imported here: command-line glue (documented by --help) and the FMU adapters'
#: build-time entry points.
SKIP = {"cli", "validate_cli", "ssp_cli", "__main__", "docs"}


def _modules():
    for folder, package in PACKAGES.items():
        for path in sorted((REPO / folder).glob("*.py")):
            if path.stem in SKIP or path.stem == "__init__":
                continue
            yield f"{package}.{path.stem}"


def _documented(doc: str, name: str) -> bool:
    """``name`` appears as a parameter entry (``name :``, ``name, other :`` or ``*name``)."""
    return re.search(rf"(^|\n)\s*\**([\w*]+\s*,\s*)*\**{re.escape(name)}\b[^\n]*(:|\n)",
                     doc) is not None


def _parameters(obj) -> list[str]:
    try:
        signature = inspect.signature(obj)
    except (TypeError, ValueError):
        return []
    return [p.name for p in signature.parameters.values()
            if p.name not in ("self", "cls") and not p.name.startswith("_")]


def _problems(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    problems = []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if not (inspect.isfunction(obj) or inspect.isclass(obj)):
            continue
        if getattr(obj, "__module__", module_name) != module_name:
            continue  # re-exported: checked where it is defined
        doc = inspect.getdoc(obj) or ""
        if not doc:
            problems.append(f"{module_name}.{name}: no docstring")
            continue
        if inspect.isfunction(obj):
            targets = [(name, obj, doc)]
        else:
            init = obj.__dict__.get("__init__")
            is_protocol = getattr(obj, "_is_protocol", False)
            targets = [(name, init, doc)] if init is not None and not is_protocol else []
            fields = getattr(obj, "__dataclass_fields__", {})
            for attr, member in obj.__dict__.items():
                if inspect.isfunction(member) and not attr.startswith("_") \
                        and attr not in fields:  # a field's default is not a method
                    member_doc = inspect.getdoc(member) or ""
                    if len(_parameters(member)) > 1 or not member_doc:
                        targets.append((f"{name}.{attr}", member, member_doc))
        for label, function, text in targets:
            if not text:
                problems.append(f"{module_name}.{label}: no docstring")
                continue
            missing = [p for p in _parameters(function) if not _documented(text, p)]
            if missing and not text.startswith(("Called ", "Same as")):
                problems.append(f"{module_name}.{label}: parameters not described: "
                                f"{', '.join(missing)}")
    return problems


@pytest.mark.parametrize("module_name", list(_modules()))
def test_public_api_is_documented(module_name):
    problems = _problems(module_name)
    assert not problems, "\n".join(problems)
