"""Parse: a scenario file → plain data with source locations (:class:`ScenarioDocument`).

Parsing knows the file formats and nothing of FMUs: a TOML scenario (``docs/scenarios.md``)
with its ``extends`` chain merged, and ``--set`` overrides applied on top. Other formats (an
SSP archive, quadcosim.interop) and data built in memory (a campaign sample) produce the same
:class:`ScenarioDocument`, so that :func:`~quadcosim.orchestrator.resolve.resolve_scenario`
checks every scenario with the same code and names the place of every problem: the file
and line, the archive member and element, or the ``--set`` argument.
"""

from __future__ import annotations

import copy
import json
import math
import re
import tomllib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from quadcosim.errors import UserError

FieldPath = tuple[str | int, ...]
#: Deepest nesting of tables and arrays a scenario or campaign may have (one needs three or
#: four): deeper input is refused at once, before code that walks it recursively could hit
#: Python's recursion limit.
MAX_NESTING = 32


def nesting_error(value, limit: int = MAX_NESTING) -> str | None:
    """Why ``value`` is nested too deeply, or None.

    Parameters
    ----------
    value : object
        Parsed TOML: tables (dict) and arrays (list) of values.
    limit : int
        The deepest nesting allowed (a scalar or an empty table is depth 1).
    """
    stack = [(value, 1)]
    while stack:
        item, depth = stack.pop()
        if isinstance(item, (dict, list)):
            if depth > limit:
                return f"tables and arrays nested more than {limit} levels deep"
            stack.extend((child, depth + 1) for child in
                         (item.values() if isinstance(item, dict) else item))
    return None


def _toml_loads(text: str) -> dict:
    """``tomllib.loads``, with input nested beyond Python's recursion limit as a decode error."""
    try:
        data = tomllib.loads(text)
    except RecursionError:
        raise tomllib.TOMLDecodeError(f"tables and arrays nested more than {MAX_NESTING} "
                                      f"levels deep") from None
    problem = nesting_error(data)
    if problem:
        raise tomllib.TOMLDecodeError(problem)
    return data


def field_name(path: FieldPath) -> str:
    """The name of a field in messages.

    Parameters
    ----------
    path : tuple of str and int
        Keys and array indices, e.g. ``("events", 2, "time")``.

    Returns
    -------
    str
        ``events[2].time``, ``instances.plant.parameters.Ixx`` …
    """
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


@dataclass
class ScenarioDocument:
    """A scenario as the tables of a TOML file, and where each field was written.

    Attributes
    ----------
    data : dict
        The scenario table (``extends`` merged; overrides applied by :func:`with_overrides`).
    origin : Path
        The file (or archive) the scenario is named after.
    base_dir : Path
        Folder that relative FMU paths and data files are resolved against.
    locate : callable
        Field path → the place it was written (``file:line``, ``archive!/member:line``), or
        None when unknown; see :meth:`where`. Default: unknown everywhere.
    overridden : dict
        Field path → the ``--set`` argument that set it.
    """

    data: dict
    origin: Path
    base_dir: Path
    locate: Callable[[FieldPath], str | None] = lambda path: None
    overridden: dict = field(default_factory=dict)

    def where(self, *path: str | int) -> str:
        """``place: field`` for an error message about the field at ``path``.

        A field set by ``--set`` (or lying inside a table it set) is named by that argument.
        """
        for length in range(len(path), 0, -1):
            argument = self.overridden.get(tuple(path[:length]))
            if argument is not None:
                return f"--set {argument!r}: {field_name(path)}"
        place = (self.locate(tuple(path)) if path else None) or str(self.origin)
        return f"{place}: {field_name(path)}" if path else place


# --------------------------------------------------------------------------- TOML files

class TomlSource:
    """A TOML file's text, for messages that name the line of a field.

    Parameters
    ----------
    path : Path
        The file (named in messages).
    text : str
        Its content.
    """

    def __init__(self, path: Path, text: str):
        self.path, self.text = path, text
        self._lines = [line.split("#", 1)[0] for line in text.splitlines()]

    def line_of(self, needle: str) -> int | None:
        """1-based number of the first line containing ``needle`` (outside comments)."""
        return next((n for n, text in enumerate(self._lines, 1) if needle in text), None)

    def line_of_field(self, path: FieldPath) -> int | None:
        """Best-effort line of a field, e.g. ('instances', 'plant', 'step').

        Each key is searched from the line where the previous one was found; an integer is
        the n-th ``[[key]]`` table of the array named by the previous key.
        """
        line, found, key = 1, None, None
        for part in path:
            if isinstance(part, int):
                table_line = self._nth_array_table(key, part) if key else None
                if table_line is not None:
                    line = found = table_line
                continue
            key = part
            pattern = re.compile(rf"(^|[\s\[.{{,\"]){re.escape(part)}\"?\s*(=|\]|\.)")
            hit = next((n for n, text in enumerate(self._lines, 1)
                        if n >= line and pattern.search(text)), None)
            if hit is None:
                return found
            line = found = hit
        return found

    def _nth_array_table(self, key: str, index: int) -> int | None:
        count = -1
        for number, text in enumerate(self._lines, 1):
            if re.match(rf"\s*\[\[\s*{re.escape(key)}\s*\]\]", text):
                count += 1
                if count == index:
                    return number
        return None


def read_toml_file(path: Path, what: str = "scenario") -> tuple[dict, TomlSource]:
    """Table and source of a TOML file, or a one-line UserError naming the file (and the
    line of a syntax error).

    Parameters
    ----------
    path : Path
        The file.
    what : str
        What it is, for messages (``scenario``, ``campaign`` …).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise UserError(f"{path}: {what} file not found") from None
    except IsADirectoryError:
        raise UserError(f"{path}: is a folder, expected a {what} file") from None
    except (OSError, UnicodeDecodeError) as exc:
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else exc
        raise UserError(f"{path}: cannot read the {what} file ({reason})") from None
    try:
        return _toml_loads(text), TomlSource(path, text)
    except tomllib.TOMLDecodeError as exc:
        # tomllib's message ends with "(at line L, column C)".
        match = re.search(r"at line (\d+)", str(exc))
        where = f"{path}:{match.group(1)}" if match else str(path)
        raise UserError(f"{where}: TOML syntax error: {exc}") from None


def deep_merge(base: dict, override: dict) -> dict:
    """The ``extends`` rule: tables are merged key by key, arrays and scalars replaced.

    Parameters
    ----------
    base : dict
        The parent's table.
    override : dict
        The child's table, which wins.
    """
    merged = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = deep_merge(merged[key], value)
        else:
            merged[key] = value
    return merged


def _read_with_extends(path: Path, chain: tuple[Path, ...] = ()) -> tuple[dict, list[TomlSource]]:
    """The scenario with its ``extends`` chain merged; sources child first."""
    if path.resolve() in {p.resolve() for p in chain}:
        raise UserError(f"{chain[-1]}: extends: circular reference to {path}")
    data, source = read_toml_file(path)
    parent_name = data.pop("extends", None)
    if parent_name is None:
        return data, [source]
    where = f"{path}:{source.line_of('extends') or 1}: extends"
    if not isinstance(parent_name, str):
        raise UserError(f"{where}: expected a file name (string), got {parent_name!r}")
    parent_path = path.parent / parent_name
    if not parent_path.is_file():
        raise UserError(f"{where}: file not found: {parent_path}")
    parent, parent_sources = _read_with_extends(parent_path, chain + (path,))
    return deep_merge(parent, data), [source, *parent_sources]


def parse_toml(path: str | Path) -> ScenarioDocument:
    """A TOML scenario file, ``extends`` merged, as a :class:`ScenarioDocument`.

    Parameters
    ----------
    path : str or Path
        The scenario file (``docs/scenarios.md``).

    Raises
    ------
    UserError
        The file cannot be read, is not TOML, or its ``extends`` chain is broken.
    """
    path = Path(path)
    data, sources = _read_with_extends(path)

    def locate(field_path: FieldPath) -> str | None:
        # the first file of the chain (child first) that writes the field
        for source in sources:
            line = source.line_of_field(field_path)
            if line:
                return f"{source.path}:{line}"
        return None

    return ScenarioDocument(data, path, path.parent, locate)


# --------------------------------------------------------------------------- overrides

def parse_value(text: str):
    """A ``--set`` value as TOML reads it.

    Parameters
    ----------
    text : str
        A number, boolean, quoted string, array or inline table; anything else is taken as a
        plain string.

    Raises
    ------
    UserError
        Arrays or tables nested more than :data:`MAX_NESTING` levels deep.
    """
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        problem = f"tables and arrays nested more than {MAX_NESTING} levels deep"
    else:
        problem = nesting_error(value)
    if problem:
        raise UserError(problem)
    return value


def toml_literal(value) -> str:
    """A value as a one-line TOML literal, the text ``--set name=<literal>`` takes.

    Parameters
    ----------
    value : bool, int, float, str, list, tuple or dict
        Written with inline tables and arrays; floats in their shortest exact form, so they
        read back unchanged.
    """
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return "nan"
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string: JSON's escapes are valid TOML
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_literal(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(str(k))} = {toml_literal(v)}"
                               for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def with_overrides(document: ScenarioDocument, overrides: Sequence[str]) -> ScenarioDocument:
    """A copy of a document with ``--set`` overrides applied, each remembered for messages.

    Parameters
    ----------
    document : ScenarioDocument
        Not modified.
    overrides : sequence of str
        See below.

    Notes
    -----
    ``inst.var=value`` sets a parameter (or an unconnected input's start value) of an
    instance; ``field=value`` sets a top-level field (``stop_time=10``).

    Raises
    ------
    UserError
        An override that is not ``name=value`` or names an unknown instance.
    """
    data = copy.deepcopy(document.data)
    overridden = dict(document.overridden)
    for item in overrides:
        name, sep, value_text = str(item).partition("=")
        name = name.strip()
        if not sep or not name:
            raise UserError(f"--set {item!r}: expected inst.var=value or field=value")
        try:
            value = parse_value(value_text.strip())
        except UserError as exc:
            raise UserError(f"--set {item!r}: {exc}") from None
        if "." in name:
            instance, var = name.split(".", 1)
            instances = data.get("instances")
            if not isinstance(instances, dict) or not isinstance(instances.get(instance), dict):
                known = ", ".join(instances) if isinstance(instances, dict) else "none"
                raise UserError(f"--set {item!r}: unknown instance {instance!r} "
                                f"(instances: {known or 'none'})")
            parameters = instances[instance].setdefault("parameters", {})
            if not isinstance(parameters, dict):
                raise UserError(f"--set {item!r}: instances.{instance}.parameters is not a "
                                f"table")
            parameters[var] = value
            overridden[("instances", instance, "parameters", var)] = item
        else:
            data[name] = value
            overridden[(name,)] = item
    return ScenarioDocument(data, document.origin, document.base_dir, document.locate,
                            overridden)


__all__ = ["MAX_NESTING", "FieldPath", "ScenarioDocument", "TomlSource", "deep_merge", "field_name",
           "nesting_error", "parse_toml", "parse_value", "read_toml_file", "toml_literal",
           "with_overrides"]
