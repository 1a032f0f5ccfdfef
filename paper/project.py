"""The project's FMUs and scenarios: what ``quadcosim run`` resolves that the master does not.

- :class:`ProjectResolver` — the FMU resolver of ``quadcosim run``: an instance whose ``fmu``
  is one of :data:`PROJECT_FMUS` gets the project's FMU, built (content-hash cached) into
  ``build/fmus/`` of the checkout (or the user's cache: ``quadcosim.fmus.build.DEFAULT_OUT``);
  anything else is a file path, relative to the scenario.
- :func:`load` — a TOML scenario or an SSP archive (by suffix), resolved with it, with the
  paths rule of the project's parameters applied (below).
- the packaged scenarios, found by name: :mod:`quadcosim.paper.catalogue`.

Relative paths in parameters (``mpc.waypoints_file``): one written in a scenario file is
relative to that file's folder; one given with ``--set`` is relative to the working folder.
:func:`load` makes both absolute, so that the FMU (which knows neither folder) and the
metrics read the same file.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from quadcosim.errors import UserError
from quadcosim.fmus.build import FMUS
from quadcosim.orchestrator.fmu import PathResolver
from quadcosim.orchestrator.parse import ScenarioDocument, parse_toml, toml_literal
from quadcosim.orchestrator.resolve import resolve_scenario
from quadcosim.orchestrator.structure import Scenario

#: The project's FMUs by name (``fmu = "QuadrotorPlant"`` in a scenario): fmus/build.py's table.
PROJECT_FMUS = tuple(FMUS)
#: Parameters of the project's FMUs that name files (the paths rule of the module docstring).
PATH_PARAMETERS = ("waypoints_file",)


def build_fmus(out_dir: Path | None = None) -> dict[str, Path]:
    """Build the project's FMUs when missing or stale (content-hash cached).

    Parameters
    ----------
    out_dir : Path, optional
        Default ``quadcosim.fmus.build.DEFAULT_OUT`` (``build/fmus/`` of the checkout).

    Returns
    -------
    dict of str to Path
        FMU name → its ``.fmu`` file.
    """
    from quadcosim.fmus.build import DEFAULT_OUT, build_all

    return {name: Path(path) for name, path in build_all(out_dir or DEFAULT_OUT).items()}


class ProjectResolver:
    """FMU resolver: the project's FMUs by name (built when missing or stale), else paths.

    Parameters
    ----------
    out_dir : Path, optional
        Where the project's FMUs are built (default ``quadcosim.fmus.build.DEFAULT_OUT``).
    """

    def __init__(self, out_dir: Path | None = None):
        self.out_dir = out_dir
        self._built: dict[str, Path] | None = None

    def __call__(self, spec: str, base_dir: Path, where: str) -> Path:
        if spec in PROJECT_FMUS:
            if self._built is None:
                self._built = build_fmus(self.out_dir)
            return self._built[spec]
        try:
            return PathResolver()(spec, base_dir, where)
        except UserError as exc:
            hint = "" if spec.endswith(".fmu") else \
                f"; a project FMU is one of {', '.join(PROJECT_FMUS)}"
            raise UserError(f"{exc}{hint}") from None


def parse(path: str | Path) -> ScenarioDocument:
    """A scenario file as data.

    Parameters
    ----------
    path : str or Path
        A TOML scenario, or an SSP archive (``.ssp``, quadcosim.interop).
    """
    path = Path(path)
    if path.suffix.lower() == ".ssp":
        from quadcosim.interop import parse_ssp

        return parse_ssp(path)
    return parse_toml(path)


def absolute_paths(document: ScenarioDocument, overrides: Sequence[str] = ()
                   ) -> list[str]:
    """Overrides with file parameters made absolute, and the document's likewise (in place).

    Parameters
    ----------
    document : ScenarioDocument
        Its instances' :data:`PATH_PARAMETERS` are made absolute against its folder.
    overrides : sequence of str
        ``--set`` overrides; the returned copy has those parameters absolute against the
        working folder.

    Notes
    -----
    A relative path in the document is taken against its folder; one in an override against
    the working folder (the module docstring's rule).
    """
    instances = document.data.get("instances")
    # not validated yet: a malformed table is left for resolve_scenario to name
    for spec in instances.values() if isinstance(instances, dict) else ():
        parameters = spec.get("parameters") if isinstance(spec, dict) else None
        if not isinstance(parameters, dict):
            continue
        for name in PATH_PARAMETERS:
            value = parameters.get(name)
            if isinstance(value, str) and value and not Path(value).is_absolute():
                parameters[name] = str((document.base_dir / value).resolve())
    fixed = []
    for item in overrides:
        name, sep, value = str(item).partition("=")
        if sep and name.strip().rpartition(".")[2] in PATH_PARAMETERS:
            text = value.strip().strip("\"'")
            if text and not Path(text).is_absolute():
                item = f"{name.strip()}={toml_literal(str(Path(text).resolve()))}"
        fixed.append(item)
    return fixed


def load(path: str | Path, overrides: Sequence[str] = (), algorithm: str | None = None,
         resolver=None) -> Scenario:
    """Parse and resolve a scenario file (TOML or SSP) the way ``quadcosim run`` does.

    Parameters
    ----------
    path : str or Path
        The scenario file or SSP archive.
    overrides : sequence of str
        ``--set`` overrides.
    algorithm : str, optional
        ``gauss-seidel`` or ``jacobi``.
    resolver : FmuResolver, optional
        Default :class:`ProjectResolver` (builds the project's FMUs when needed).
    """
    return resolve(parse(path), overrides, algorithm, resolver)


def resolve(document: ScenarioDocument, overrides: Sequence[str] = (),
            algorithm: str | None = None, resolver=None) -> Scenario:
    """Resolve a parsed scenario with the project's rule for relative paths
    (:func:`absolute_paths`): what :func:`load` does after parsing, for a document that was
    not read from a file (a campaign's worker).

    Parameters
    ----------
    document : ScenarioDocument
        Changed in place by :func:`absolute_paths`.
    overrides, algorithm, resolver
        As for :func:`load`.
    """
    overrides = absolute_paths(document, overrides)
    return resolve_scenario(document, overrides, resolver or ProjectResolver(), algorithm)


__all__ = ["PATH_PARAMETERS", "PROJECT_FMUS", "ProjectResolver",
           "absolute_paths", "build_fmus", "load", "parse", "resolve"]
