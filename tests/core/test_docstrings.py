"""The public API is documented: every public function and class of a module has a docstring,
and every parameter of such a function, of a public method or of a class constructor is
described in it (numpydoc style, as python-control's ``docstrings_test.py`` checks).

The public names of a module are its ``__all__`` when it has one, otherwise every function
and class defined in it whose name has no leading underscore; a name imported from elsewhere
is checked where it is defined. Dataclass fields count as described when they are listed
under "Attributes". Of a class, the public methods (also class and static methods) need a
docstring, and one that describes their parameters when they take more than one; public
properties need a docstring.

Not checked here (``SKIP``): the command-line glue, whose interface is the ``--help`` text
argparse builds from the ``help=`` strings (``tests/core/test_cli.py`` runs the commands):

* ``quadcosim.cli`` and ``quadcosim.__main__``, the ``quadcosim`` command itself
  (``__main__.main`` is the script's entry point);
* the sub-command modules ``quadcosim.cli.SUBCOMMANDS`` names, each an
  ``add_arguments(parser)`` / ``main(args)`` pair: today ``quadcosim.fmus.cli`` (build),
  ``quadcosim.fmus.validate_cli`` (validate), ``quadcosim.paper.cli`` (run),
  ``quadcosim.paper.inprocess`` (inprocess), ``quadcosim.analysis.cli`` (report),
  ``quadcosim.campaigns.cli`` (sweep) and ``quadcosim.paper.ssp_cli`` (export-ssp).
"""

from __future__ import annotations

import importlib
import inspect
import re

import pytest

from quadcosim.cli import SUBCOMMANDS

from ..conftest import project_modules

#: Command-line glue documented by its --help (see the module docstring).
SKIP = {"quadcosim.cli", "quadcosim.__main__",
        *(module for module, _ in SUBCOMMANDS.values())}


def _modules():
    """Every module of the project (pyproject.toml's packages) except the command-line glue
    of :data:`SKIP`."""
    return [name for name in project_modules() if name not in SKIP]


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


def _public_names(module) -> list[str]:
    """``__all__``, or else the public functions and classes the module itself defines."""
    if hasattr(module, "__all__"):
        return list(module.__all__)
    return [name for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
            and obj.__module__ == module.__name__]


def _problems(module_name: str) -> list[str]:
    module = importlib.import_module(module_name)
    problems = []
    for name in _public_names(module):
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
                if attr.startswith("_") or attr in fields:  # a field's default is no method
                    continue
                if isinstance(member, property):
                    if not (member.__doc__ or "").strip():
                        problems.append(f"{module_name}.{name}.{attr}: no docstring")
                    continue
                if isinstance(member, (classmethod, staticmethod)):
                    member = member.__func__
                if inspect.isfunction(member):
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
