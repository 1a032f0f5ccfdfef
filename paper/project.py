"""The project's FMUs and scenarios: what ``quadcosim run`` resolves that the master does not.

- :class:`ProjectResolver` — the FMU resolver of ``quadcosim run``: an instance whose ``fmu``
  is one of :data:`PROJECT_FMUS` gets the project's FMU of the chosen flavour, built
  (content-hash cached) into ``build/fmus/`` of the checkout (or the user's cache:
  ``quadcosim.fmus.build.DEFAULT_OUT``) — except the native ones of an installed wheel,
  which carries them prebuilt (:func:`prebuilt_fmus`); anything else is a file path,
  relative to the scenario.
- the FMUs' flavour (:data:`FLAVOURS`, docs/fmus.md): ``pythonfmu`` (the default),
  ``native`` (the native FMUs as FMI 2.0) or ``native-fmi3`` (as FMI 3.0), chosen by
  ``--fmus`` / ``fmus=`` of the API, else by the scenario's top-level ``fmus`` field, which
  :func:`resolve` takes out of the document (the orchestrator does not know the project's
  FMUs, so its schema has no such field); :func:`fmu_flavours` reads back which flavour and
  FMI version each instance's FMU file is (``summary.json``).
- :func:`load` — a TOML scenario or an SSP archive (by suffix), resolved with it, with the
  paths rule of the project's parameters applied (below).
- the packaged scenarios, found by name: :mod:`quadcosim.paper.catalogue`.

Relative paths in parameters (``mpc.waypoints_file``): one written in a scenario file is
relative to that file's folder; one given with ``--set`` is relative to the working folder.
:func:`load` makes both absolute, so that the FMU (which knows neither folder) and the
metrics read the same file.
"""

from __future__ import annotations

import json
import warnings
import zipfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from quadcosim.errors import UserError
from quadcosim.fmus.variables import INTERFACES
from quadcosim.orchestrator.fmu import PathResolver
from quadcosim.orchestrator.parse import ScenarioDocument, parse_toml, toml_literal
from quadcosim.orchestrator.resolve import resolve_scenario
from quadcosim.orchestrator.structure import Scenario

#: The project's FMUs by name (``fmu = "QuadrotorPlant"`` in a scenario): those of the tables
#: both flavours are generated from (``quadcosim.fmus.variables.INTERFACES``).
PROJECT_FMUS = tuple(INTERFACES)
#: Parameters of the project's FMUs that name files (the paths rule of the module docstring).
PATH_PARAMETERS = ("waypoints_file",)
#: The flavours of the project's FMUs a run chooses among: the pythonfmu FMUs (FMI 2.0; they
#: run the Python models), the native FMUs (C, no Python) as FMI 2.0, and as FMI 3.0.
FLAVOURS = ("pythonfmu", "native", "native-fmi3")
#: The flavour when neither the caller nor the scenario chooses one.
DEFAULT_FLAVOUR = "pythonfmu"
#: The scenario's top-level field that chooses the flavour (``fmus = "native"``).
FLAVOUR_FIELD = "fmus"
#: The FMI version of each flavour's FMUs.
FMI_VERSIONS = {"pythonfmu": "2.0", "native": "2.0", "native-fmi3": "3.0"}
#: The build record inside each project FMU (both flavours' builds write it).
_BUILD_INFO = "resources/quadcosim_build.json"


def check_flavour(value, where: str) -> str:
    """``value`` if it is one of :data:`FLAVOURS`, else a one-line UserError.

    Parameters
    ----------
    value : object
        The flavour asked for.
    where : str
        Start of the message: the option or field that gave it (``fmus``,
        ``scenarios/x.toml:3: fmus``).
    """
    if isinstance(value, str) and value in FLAVOURS:
        return value
    raise UserError(f"{where}: expected one of {', '.join(map(repr, FLAVOURS))}, got {value!r}")


def build_fmus(out_dir: Path | None = None, flavour: str = DEFAULT_FLAVOUR) -> dict[str, Path]:
    """Build the project's FMUs of one flavour when missing or stale (content-hash cached).

    Parameters
    ----------
    out_dir : Path, optional
        The pythonfmu FMUs' folder; the native ones go into ``out_dir/native/fmi2/`` and
        ``…/fmi3/`` (the layout of ``quadcosim build --out``). Default
        ``quadcosim.fmus.build.DEFAULT_OUT`` and ``quadcosim.fmus.native.build.DEFAULT_OUT``
        (``build/fmus/`` and ``build/fmus/native/`` of the checkout). With no ``out_dir``, an
        installed wheel's native flavours are its prebuilt FMUs (:func:`prebuilt_fmus`):
        nothing is compiled.
    flavour : str
        One of :data:`FLAVOURS`. Only that flavour is built: the native build needs a C
        compiler and no pythonfmu, the pythonfmu build no native FMU, and a native flavour
        only the FMUs of its FMI version.

    Returns
    -------
    dict of str to Path
        FMU name → its ``.fmu`` file.
    """
    check_flavour(flavour, "fmus")
    if flavour == "pythonfmu":
        from quadcosim.fmus.build import DEFAULT_OUT, build_all

        return {name: Path(path) for name, path in build_all(out_dir or DEFAULT_OUT).items()}
    from quadcosim.fmus.native import build as native

    packaged = prebuilt_fmus(flavour) if out_dir is None else None
    if packaged is not None:
        return packaged
    built = native.build_native(Path(out_dir) / "native" if out_dir is not None
                                else native.DEFAULT_OUT, versions=(FMI_VERSIONS[flavour],))
    return {name: Path(path) for (name, version), path in built.items()}


def prebuilt_fmus(flavour: str) -> dict[str, Path] | None:
    """The native FMUs of ``flavour`` that an installed wheel carries prebuilt
    (:func:`quadcosim.places.prebuilt_native`), which :func:`build_fmus` runs outside a
    checkout instead of compiling.

    Parameters
    ----------
    flavour : str
        ``native`` or ``native-fmi3``.

    Returns
    -------
    dict of str to Path or None
        FMU name → its packaged ``.fmu``; None in a checkout (it builds its own, on demand),
        for the pythonfmu flavour (built on first use from the wheel's compiled shim), or
        when the package lacks one of the flavour's FMUs.
    """
    from quadcosim.places import CHECKOUT, prebuilt_native

    folder = prebuilt_native()
    if CHECKOUT is not None or folder is None or flavour == "pythonfmu":
        return None
    from quadcosim.fmus.native import build as native

    found = {name: path for (name, version), path in native.fmu_paths(folder).items()
             if version == FMI_VERSIONS[flavour]}
    return found if all(path.is_file() for path in found.values()) else None


class ProjectResolver:
    """FMU resolver: the project's FMUs by name (built when missing or stale), else paths.

    Parameters
    ----------
    out_dir : Path, optional
        Where the project's FMUs are built (see :func:`build_fmus`).
    flavour : str
        Which of :data:`FLAVOURS` a project FMU's name resolves to (default
        :data:`DEFAULT_FLAVOUR`); only that flavour is built, and only when a scenario names
        a project FMU.

    Attributes
    ----------
    used : bool
        Whether a name resolved to a project FMU.
    """

    def __init__(self, out_dir: Path | None = None, flavour: str = DEFAULT_FLAVOUR):
        self.out_dir = out_dir
        self.flavour = check_flavour(flavour, "fmus")
        self.used = False
        self._built: dict[str, Path] | None = None

    def __call__(self, spec: str, base_dir: Path, where: str) -> Path:
        if spec in PROJECT_FMUS:
            if self._built is None:
                self._built = build_fmus(self.out_dir, self.flavour)
            if spec not in self._built:
                raise UserError(f"{where}: {spec} has no FMU of the flavour {self.flavour!r}")
            self.used = True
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


def take_flavour(document: ScenarioDocument, overrides: Sequence[str] = (),
                 fmus: str | None = None) -> tuple[str, bool]:
    """The flavour a scenario runs with, its ``fmus`` field taken out of the document.

    Parameters
    ----------
    document : ScenarioDocument
        Its top-level :data:`FLAVOUR_FIELD` is checked and removed (in place): the
        orchestrator's schema does not know it.
    overrides : sequence of str
        ``--set`` overrides; one of the field is refused (the flavour has its own option).
    fmus : str, optional
        The caller's choice (``--fmus``, ``fmus=``), which wins over the scenario's.

    Returns
    -------
    flavour : str
        The caller's choice, else the scenario's field, else :data:`DEFAULT_FLAVOUR`.
    chosen : bool
        Whether the caller or the scenario chose it.

    Raises
    ------
    UserError
        A value not in :data:`FLAVOURS` (naming the option, or the file, line and field), or
        a ``--set fmus=…``.
    """
    for item in overrides:
        if str(item).partition("=")[0].strip() == FLAVOUR_FIELD:
            raise UserError(f"--set {item!r}: the FMUs' flavour is not set with --set; choose "
                            f"it with --fmus (in Python fmus=), one of {', '.join(FLAVOURS)}")
    written = FLAVOUR_FIELD in document.data
    if written:
        check_flavour(document.data[FLAVOUR_FIELD], document.where(FLAVOUR_FIELD))
    value = document.data.pop(FLAVOUR_FIELD, None)
    if fmus is not None:
        return check_flavour(fmus, "fmus"), True
    return (value, True) if written else (DEFAULT_FLAVOUR, False)


def load(path: str | Path, overrides: Sequence[str] = (), algorithm: str | None = None,
         resolver=None, fmus: str | None = None) -> Scenario:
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
        Default :class:`ProjectResolver` of the flavour (builds the project's FMUs of that
        flavour when needed).
    fmus : str, optional
        The FMUs' flavour, one of :data:`FLAVOURS` (``--fmus``); default the scenario's
        ``fmus`` field, else :data:`DEFAULT_FLAVOUR`.
    """
    return resolve(parse(path), overrides, algorithm, resolver, fmus)


def resolve(document: ScenarioDocument, overrides: Sequence[str] = (),
            algorithm: str | None = None, resolver=None, fmus: str | None = None) -> Scenario:
    """Resolve a parsed scenario with the project's rule for relative paths
    (:func:`absolute_paths`) and its FMUs' flavour (:func:`take_flavour`): what :func:`load`
    does after parsing, for a document that was not read from a file (a campaign's worker).

    Parameters
    ----------
    document : ScenarioDocument
        Changed in place by :func:`absolute_paths` and :func:`take_flavour`.
    overrides, algorithm, resolver, fmus
        As for :func:`load`.

    Warns
    -----
    UserWarning
        A flavour was chosen but no instance names a project FMU (an SSP archive, FMUs by
        path): the flavour changes nothing.
    """
    flavour, chosen = take_flavour(document, overrides, fmus)
    overrides = absolute_paths(document, overrides)
    resolver = resolver or ProjectResolver(flavour=flavour)
    scenario = resolve_scenario(document, overrides, resolver, algorithm)
    if chosen and isinstance(resolver, ProjectResolver) and not resolver.used:
        warnings.warn(f"fmus = {flavour!r}: no instance of {document.origin} names one of the "
                      f"project's FMUs ({', '.join(PROJECT_FMUS)}), so the flavour changes "
                      f"nothing", stacklevel=2)
    return scenario


def fmu_flavour(path: str | Path, fmi_version: str) -> str | None:
    """Which flavour an FMU file is.

    Parameters
    ----------
    path : str or Path
        An ``.fmu`` file.
    fmi_version : str
        Its FMI version (``FmuDescription.fmi_version``, read with its model description).

    Returns
    -------
    str or None
        One of :data:`FLAVOURS` for a project FMU (from its build record,
        ``resources/quadcosim_build.json``), None for any other FMU or an unreadable record.
    """
    try:
        with zipfile.ZipFile(path) as archive:
            names = set(archive.namelist())
            info = json.loads(archive.read(_BUILD_INFO)) if _BUILD_INFO in names else {}
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    if not isinstance(info, dict) or info.get("fmu") not in PROJECT_FMUS:
        return None
    if info.get("flavour") == "native":
        return "native-fmi3" if fmi_version == "3.0" else "native"
    return "pythonfmu" if "pythonfmu_version" in info else None


def fmu_flavours(scenario: Scenario) -> dict[str, dict]:
    """Each instance's FMU flavour and FMI version (``summary.json``'s instances).

    Parameters
    ----------
    scenario : Scenario
        A resolved scenario.

    Returns
    -------
    dict of str to dict
        Instance → ``{"flavour": …, "fmi_version": …}`` (:func:`fmu_flavour`).
    """
    found: dict[Path, str | None] = {}
    out = {}
    for name, inst in scenario.instances.items():
        path = Path(inst.fmu.path)
        if path not in found:
            found[path] = fmu_flavour(path, inst.fmu.fmi_version)
        out[name] = {"flavour": found[path], "fmi_version": inst.fmu.fmi_version}
    return out


def scenario_flavour(flavours: Mapping[str, Mapping]) -> str | None:
    """The flavour of a scenario's project FMUs.

    Parameters
    ----------
    flavours : mapping
        :func:`fmu_flavours` of the scenario.

    Returns
    -------
    str or None
        Their one flavour; ``"mixed"`` when they are of several; None when no instance's FMU
        is a project FMU.
    """
    kinds = {entry["flavour"] for entry in flavours.values() if entry["flavour"] is not None}
    return kinds.pop() if len(kinds) == 1 else ("mixed" if kinds else None)


__all__ = ["DEFAULT_FLAVOUR", "FLAVOURS", "FLAVOUR_FIELD", "FMI_VERSIONS", "PATH_PARAMETERS",
           "PROJECT_FMUS", "ProjectResolver", "absolute_paths", "build_fmus", "check_flavour",
           "fmu_flavour", "fmu_flavours", "load", "parse", "prebuilt_fmus", "resolve",
           "scenario_flavour", "take_flavour"]
