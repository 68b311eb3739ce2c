"""Reading ``tasks.yaml``: YAML composed with line numbers, defaults merged, errors located.

Every error names the file, the 1-based line and the dotted field path, plus a "did you
mean" suggestion where one exists::

    tasks.yaml:12: tasks.hz1/trajectory-v0.profiles.ci.horizn: unknown key 'horizn'; did you mean 'horizon'?

How the file is read:

* YAML is *composed* to a node graph (not loaded), so every mapping key and value keeps its
  line; duplicate keys, which PyYAML would silently collapse to the last one, are errors that
  name both lines.
* ``defaults`` is merged under every task: task keys win, nested mappings are merged key by
  key, anything else (lists included) is replaced as a whole. The origin of every merged
  value is remembered, so an error in an inherited value points at ``defaults`` in the file.
* Each merged task is validated by :class:`~benchmark.tasks.models.Task` (pydantic,
  ``strict``, ``extra="forbid"``), and the pydantic error ``loc`` is mapped back to the node
  it came from.
* ``extends: builtin`` (or a path relative to the file) makes the file an extension of
  another registry, the benchmark's own ``tasks.yaml`` for ``builtin``: its tasks come
  after that registry's (an id defined there is an error), its ``defaults`` merge over
  that registry's, and it takes that registry's ``base_seed``, so the shipped tasks keep
  their seeds and results. An error in an inherited default names the file it is in.
* ``datasets:`` declares datasets of one's own (:mod:`benchmark.userdata`), which the
  file's tasks may then use; they are registered (:func:`benchmark.datasets.get_dataset`
  finds them) once the whole file is valid.
"""

from __future__ import annotations

import os
import types
import typing
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Union

import yaml
from pydantic import BaseModel, ValidationError

from benchmark.datasets import DATASETS, DatasetSpec, register_user_dataset
from benchmark.tasks.models import (
    DEFAULT_TASKS_PATH,
    FILE_DATASETS,
    SUPPORTED_SCHEMA_VERSIONS,
    Task,
    TaskConfigError,
    TaskRegistry,
    _CityflowFiles,
    _DatasetDecl,
    _describe,
    _display_path,
    _FileHeader,
    _SumoFiles,
    _unknown_key,
)
from benchmark.userdata import DeclarationError, lock_path, spec_from_declaration

__all__ = ["DEFAULT_TASKS_PATH", "load_tasks"]



@dataclass(frozen=True)
class _Origin:
    """Where a value of the (merged) configuration was written.

    Attributes:
        display: Dotted path in the file, e.g. ``defaults.profiles.ci``.
        line: 1-based line where the value starts.
        key_line: 1-based line of the key that names the value.
        file: The file, if not the one being read (a default inherited through
            ``extends``).
    """

    display: str
    line: int
    key_line: int
    file: str = ""


_Loc = tuple[str | int, ...]
_MISSING: Any = object()


def _join(display: str, part: str | int) -> str:
    if isinstance(part, int):
        return f"{display}[{part}]"
    return f"{display}.{part}" if display else part


def _line_of_offset(text: str, offset: int) -> int:
    return text.count("\n", 0, offset) + 1


class _Loader:
    """Reads one task file; holds what error messages need (file name, line origins)."""

    def __init__(self, path: Path, chain: tuple[Path, ...] = ()) -> None:
        self.path = path
        self.file = _display_path(path)
        self.origins: dict[_Loc, _Origin] = {}
        # The files that extend this one (to refuse an ``extends`` cycle).
        self.chain = chain
        # After load(): this file's defaults merged over those of the file it extends, and
        # where each of their values was written (for the files that extend this one).
        self.effective_defaults: dict[str, Any] = {}
        self.default_origins: dict[_Loc, _Origin] = {}
        self._base_defaults: dict[str, Any] = {}

    def error(
        self, message: str, line: int | None, field: str | None = None,
        column: int | None = None, file: str = "",
    ) -> TaskConfigError:
        return TaskConfigError(message, file or self.file, line, field or None, column)

    # ---- YAML -------------------------------------------------------------------------

    def read_text(self) -> str:
        try:
            raw = self.path.read_bytes()
        except OSError as exc:
            raise self.error(f"cannot read task file: {exc.strerror or exc}", None) from None
        try:
            return raw.decode("utf-8")
        except UnicodeDecodeError as exc:
            line = raw.count(b"\n", 0, exc.start) + 1
            raise self.error(f"not valid UTF-8 ({exc.reason})", line) from None

    def compose(self, text: str) -> Any:
        """Parse YAML into plain data, recording the origin of every key and value."""
        # The pure-Python loader, not CSafeLoader: its error messages are the same on every
        # machine, and the file is small.
        loader = yaml.SafeLoader(text)
        try:
            root = loader.get_single_node()
            if root is None:
                raise self.error("the file is empty; it needs schema_version, base_seed, "
                                 "defaults and tasks", 1)
            return self._build(loader, root, (), "", root.start_mark.line + 1, frozenset())
        except yaml.MarkedYAMLError as exc:
            raise self._yaml_error(exc) from None
        except yaml.reader.ReaderError as exc:
            raise self.error(
                f"malformed YAML: {exc.reason} (character {exc.character!r})",
                _line_of_offset(text, exc.position),
            ) from None
        except yaml.YAMLError as exc:
            raise self.error(f"malformed YAML: {exc}", None) from None
        finally:
            loader.dispose()

    def _yaml_error(self, exc: yaml.MarkedYAMLError) -> TaskConfigError:
        mark = exc.problem_mark or exc.context_mark
        message = f"malformed YAML: {exc.problem or exc.context or 'syntax error'}"
        if exc.context and exc.problem:
            context = exc.context
            cm = exc.context_mark
            # Name where the construct started, unless that is where the problem is.
            if cm is not None and (
                mark is None or (cm.line, cm.column) != (mark.line, mark.column)
            ):
                context += f" that started at line {cm.line + 1}, column {cm.column + 1}"
            message += f" ({context})"
        if mark is None:
            return self.error(message, None)
        return self.error(message, mark.line + 1, column=mark.column + 1)

    def _build(
        self, loader: yaml.SafeLoader, node: yaml.Node, path: _Loc, display: str,
        key_line: int, ancestors: frozenset[int],
    ) -> Any:
        line = node.start_mark.line + 1
        self.origins[path] = _Origin(display, line, key_line)
        if id(node) in ancestors:
            raise self.error("recursive YAML alias", line, display)
        inner = ancestors | {id(node)}
        if isinstance(node, yaml.ScalarNode):
            return loader.construct_object(node, deep=True)
        if isinstance(node, yaml.SequenceNode):
            return [
                self._build(loader, child, (*path, i), _join(display, i),
                            child.start_mark.line + 1, inner)
                for i, child in enumerate(node.value)
            ]
        assert isinstance(node, yaml.MappingNode)
        result: dict[str, Any] = {}
        first_line: dict[str, int] = {}
        for key_node, value_node in node.value:
            kline = key_node.start_mark.line + 1
            if key_node.tag == "tag:yaml.org,2002:merge":
                # '<<' would hide where a value came from; sharing is what defaults is for.
                raise self.error("YAML merge keys ('<<') are not supported; put shared "
                                 "settings under 'defaults'", kline, display)
            key = (loader.construct_object(key_node, deep=True)
                   if isinstance(key_node, yaml.ScalarNode) else _MISSING)
            if not isinstance(key, str):
                shown = "a mapping or list" if key is _MISSING else _describe(key)
                raise self.error(f"mapping keys must be strings, got {shown}; quote the key",
                                 kline, display)
            if key in result:
                what = "task id" if path == ("tasks",) else "key"
                raise self.error(
                    f"duplicate {what} {key!r} (first defined at line {first_line[key]})",
                    kline, _join(display, key),
                )
            first_line[key] = kline
            result[key] = self._build(loader, value_node, (*path, key), _join(display, key),
                                      kline, inner)
        return result

    # ---- validation -------------------------------------------------------------------

    def validation_error(
        self, exc: ValidationError, origins: dict[_Loc, _Origin], model: type[BaseModel],
    ) -> TaskConfigError:
        """Map pydantic's errors to one: the first in file order, "missing" ones last.

        A mistyped key yields both "unknown key 'horizn'" and "missing 'horizon'"; the
        unknown key is the cause and the one that says what to fix, so it wins.
        """
        ranked = [
            (err["type"] == "missing", self._translate(err, origins, model))
            for err in exc.errors()
        ]
        return min(ranked, key=lambda r: (r[0], r[1].line or 0))[1]

    def _translate(
        self, err: Any, origins: dict[_Loc, _Origin], model: type[BaseModel],
    ) -> TaskConfigError:
        loc: _Loc = tuple(err["loc"])
        etype: str = err["type"]
        ctx: dict[str, Any] = err.get("ctx") or {}
        if "[key]" in loc:  # a dict key failed validation (an unknown profile name)
            loc = loc[: loc.index("[key]")]
        if etype == "task_config":
            loc = (*loc, *ctx.get("subloc", ()))
        n = len(loc)
        while loc[:n] not in origins:
            n -= 1
        origin = origins[loc[:n]]
        display = origin.display
        for part in loc[n:]:
            display = _join(display, part)
        # The key's line, not the value's: for a block mapping or list the value starts on
        # the next line, while "profiles: missing 'paper'" belongs on the "profiles:" line.
        # For a missing key, this is the line of the mapping that lacks it.
        return self.error(self._message(err, loc, model), origin.key_line, display,
                          file=origin.file)

    @staticmethod
    def _message(err: Any, loc: _Loc, model: type[BaseModel]) -> str:
        etype: str = err["type"]
        ctx: dict[str, Any] = err.get("ctx") or {}
        value = err.get("input")
        if etype == "task_config":
            return str(ctx.get("msg", err["msg"]))
        if etype == "extra_forbidden":
            parent = _model_at(model, loc[:-1])
            valid = _user_fields(parent) if parent is not None else []
            return _unknown_key(str(loc[-1]), valid)
        if etype == "missing":
            # Defaults merge key by key at every depth, so either place can supply it.
            hint = " (in the task or under defaults)" if model is Task else ""
            return f"missing required key {loc[-1]!r}{hint}"
        expected = _EXPECTED.get(etype)
        if expected:
            return f"expected {expected}, got {_describe(value)}"
        if etype == "greater_than":
            return f"must be greater than {ctx['gt']}, got {_describe(value)}"
        if etype == "greater_than_equal":
            return f"must be at least {ctx['ge']}, got {_describe(value)}"
        if etype in ("too_short", "string_too_short"):
            return "must not be empty"
        msg = str(err["msg"])
        return f"{msg[:1].lower()}{msg[1:]}, got {_describe(value)}"

    def load(self) -> TaskRegistry:
        data = self.compose(self.read_text())
        if not isinstance(data, dict):
            raise self.error(
                f"the top level must be a mapping with keys schema_version, base_seed, "
                f"defaults and tasks, got {_describe(data)}", 1,
            )
        root = self.origins[()]
        self._check_schema_version(data, root)
        try:
            header = _FileHeader.model_validate(data)
        except ValidationError as exc:
            raise self.validation_error(exc, self.origins, _FileHeader) from None
        base = self._base(header) if header.extends is not None else None
        if base is None and header.base_seed is None:
            raise self.error("missing required key 'base_seed' (or extend a registry with "
                             "'extends: builtin', whose base_seed the file then takes)",
                             root.line, "base_seed")
        if base is not None and header.base_seed is not None and (
                header.base_seed != base.base_seed):
            o = self.origins[("base_seed",)]
            raise self.error(
                f"a file that extends another takes its base_seed ({base.base_seed}), so that "
                f"its tasks keep their seeds; remove this base_seed", o.key_line, "base_seed")
        if not header.tasks and not header.datasets:
            o = self.origins.get(("tasks",), root)
            raise self.error("no tasks defined", o.key_line, "tasks")
        allowed = _user_fields(Task)
        for key in header.defaults:
            if key not in allowed:
                o = self.origins[("defaults", key)]
                raise self.error(_unknown_key(key, allowed), o.key_line, o.display)
        self._merge_defaults(data.get("defaults", _MISSING), base)
        datasets = dict(base.datasets) if base is not None else {}
        datasets.update(self._datasets(header.datasets, base))
        tasks: dict[str, Task] = dict(base.tasks) if base is not None else {}
        token = FILE_DATASETS.set(tuple(datasets))
        try:
            for task_id, body in header.tasks.items():
                if task_id in tasks:
                    o = self.origins[("tasks", task_id)]
                    raise self.error(
                        f"task id {task_id!r} is already defined at {tasks[task_id].source}, "
                        f"in the registry this file extends; give your task an id of its own "
                        f"(e.g. a new -v<N>)", o.key_line, o.display)
                tasks[task_id] = self._task(task_id, body, self.effective_defaults)
        finally:
            FILE_DATASETS.reset(token)
        for spec in datasets.values():
            register_user_dataset(spec)
        base_seed = base.base_seed if base is not None else header.base_seed
        assert base_seed is not None
        return TaskRegistry(self.path, base_seed, header.schema_version, tasks,
                            datasets=datasets, base=base)

    def _base(self, header: _FileHeader) -> TaskRegistry:
        """Load the registry ``extends`` names, keeping its effective defaults."""
        o = self.origins[("extends",)]
        assert header.extends is not None
        target = (DEFAULT_TASKS_PATH if header.extends == "builtin"
                  else self.path.parent / header.extends)
        if not target.is_file():
            raise self.error(f"extends {header.extends!r}: {target} is not a file; write "
                             f"'builtin' for the benchmark's own tasks.yaml, or a task file's "
                             f"path relative to this file", o.key_line, "extends")
        chain = (*self.chain, self.path.resolve())
        if target.resolve() in chain:
            raise self.error(f"extends {header.extends!r}: {target} extends this file again "
                             "(a cycle)", o.key_line, "extends")
        loader = _Loader(target, chain)
        base = loader.load()
        # The base's defaults, under a root of their own, carrying their file for errors.
        for loc, origin in loader.default_origins.items():
            self.origins[("<base>", *loc)] = origin
        self._base_defaults = loader.effective_defaults
        return base

    def _merge_defaults(self, own: Any, base: TaskRegistry | None) -> None:
        """This file's defaults over those of the file it extends (key by key)."""
        if base is None:
            merged = own if isinstance(own, dict) else {}
            origins = {loc: _Origin(o.display, o.line, o.key_line, o.file or self.file)
                       for loc, o in self.origins.items() if loc[:1] == ("defaults",)}
        else:
            origins = {}
            merged = self._merge(self._base_defaults, ("<base>", "defaults"), own,
                                 ("defaults",), ("defaults",), origins)
            merged = merged if isinstance(merged, dict) else {}
            # Tasks read the merged values' origins where they read their defaults' own.
            self.origins.update(origins)
            origins = {loc: _Origin(o.display, o.line, o.key_line, o.file or self.file)
                       for loc, o in origins.items()}
        self.effective_defaults = merged
        self.default_origins = origins

    def _datasets(self, decls: dict[str, Any],
                  base: TaskRegistry | None) -> dict[str, DatasetSpec]:
        """The ``datasets:`` section: each entry checked and its files found."""
        out: dict[str, DatasetSpec] = {}
        for ds_id, body in decls.items():
            at: _Loc = ("datasets", ds_id)
            here = self.origins[at]
            if ds_id in DATASETS or (base is not None and ds_id in base.datasets):
                where = "a shipped dataset" if ds_id in DATASETS else "declared in the " \
                    "registry this file extends"
                raise self.error(f"dataset id {ds_id!r} is {where}; give yours another id",
                                 here.key_line, here.display)
            origins: dict[_Loc, _Origin] = {}
            self._copy_origins(body, at, (), origins)
            try:
                decl = _DatasetDecl.model_validate(body)
            except ValidationError as exc:
                raise self.validation_error(exc, origins, _DatasetDecl) from None
            for kind, model in (("cityflow", _CityflowFiles), ("sumo", _SumoFiles)):
                value = getattr(decl, kind)
                if isinstance(value, dict):
                    sub: dict[_Loc, _Origin] = {}
                    self._copy_origins(value, (*at, kind), (), sub)
                    try:
                        model.model_validate(value)
                    except ValidationError as exc:
                        raise self.validation_error(exc, sub, model) from None
            try:
                out[ds_id] = spec_from_declaration(
                    ds_id, decl.model_dump(), self.path.parent,
                    # Absolute: manifests record it, and workers may run elsewhere.
                    declared_in=f"{self.path.resolve()}:{here.key_line}",
                    lock_file=lock_path(self.path.resolve()))
            except DeclarationError as exc:
                loc: _Loc = (*at, *exc.where)
                while loc not in self.origins:
                    loc = loc[:-1]
                o = self.origins[loc]
                raise self.error(exc.message, o.key_line,
                                 ".".join(str(p) for p in (*at, *exc.where))) from None
        return out

    def _check_schema_version(self, data: dict[str, Any], root: _Origin) -> None:
        # Checked before anything else: a file of another version should get one clear
        # message, not a list of unknown keys.
        supported = ", ".join(str(v) for v in SUPPORTED_SCHEMA_VERSIONS)
        version = data.get("schema_version", _MISSING)
        if version is _MISSING:
            raise self.error(
                f"missing required key 'schema_version'; this version of LearnSim Bench "
                f"reads schema_version {supported}", root.line, "schema_version",
            )
        if (isinstance(version, bool) or not isinstance(version, int)
                or version not in SUPPORTED_SCHEMA_VERSIONS):
            o = self.origins[("schema_version",)]
            raise self.error(
                f"unsupported schema_version {version!r}; this version of LearnSim Bench "
                f"reads schema_version {supported} only (upgrade LearnSim Bench or convert "
                f"the file)", o.line, "schema_version",
            )

    def _task(self, task_id: str, body: Any, defaults: dict[str, Any]) -> Task:
        here = self.origins[("tasks", task_id)]
        if not isinstance(body, dict):
            raise self.error(f"expected a mapping, got {_describe(body)}", here.key_line,
                             here.display)
        if "id" in body:
            o = self.origins[("tasks", task_id, "id")]
            raise self.error("the task id is the mapping key; remove this 'id' field",
                             o.key_line, o.display)
        origins: dict[_Loc, _Origin] = {}
        merged = self._merge(defaults, ("defaults",), body, ("tasks", task_id), (), origins)
        merged["id"] = task_id
        # Errors about the id point at the key that is the id.
        origins[("id",)] = _Origin(here.display, here.key_line, here.key_line)
        try:
            task = Task.model_validate(merged)
        except ValidationError as exc:
            raise self.validation_error(exc, origins, Task) from None
        task._source = (self.file, here.key_line)
        return task

    def _merge(
        self, default: Any, default_at: _Loc, override: Any, override_at: _Loc,
        rel: _Loc, origins: dict[_Loc, _Origin],
    ) -> Any:
        """Merge ``override`` over ``default``, recording each result value's origin."""
        if isinstance(default, dict) and isinstance(override, dict):
            origins[rel] = self.origins[override_at]
            merged: dict[str, Any] = {}
            for key in [*default, *(k for k in override if k not in default)]:
                merged[key] = self._merge(
                    default.get(key, _MISSING), (*default_at, key),
                    override.get(key, _MISSING), (*override_at, key),
                    (*rel, key), origins,
                )
            return merged
        if override is not _MISSING:
            self._copy_origins(override, override_at, rel, origins)
            return override
        self._copy_origins(default, default_at, rel, origins)
        return default

    def _copy_origins(
        self, value: Any, at: _Loc, rel: _Loc, origins: dict[_Loc, _Origin],
    ) -> None:
        origins[rel] = self.origins[at]
        if isinstance(value, dict):
            for key, child in value.items():
                self._copy_origins(child, (*at, key), (*rel, key), origins)
        elif isinstance(value, list):
            for i, child in enumerate(value):
                self._copy_origins(child, (*at, i), (*rel, i), origins)


_EXPECTED: dict[str, str] = {
    "float_type": "a number",
    "float_parsing": "a number",
    "finite_number": "a finite number",
    "int_type": "an integer",
    "int_parsing": "an integer",
    "int_from_float": "an integer",
    "string_type": "a string",
    "bool_type": "true or false",
    "list_type": "a list",
    "dict_type": "a mapping",
    "model_type": "a mapping",
    "model_attributes_type": "a mapping",
}


def _user_fields(model: type[BaseModel]) -> list[str]:
    """Keys a user may write for ``model`` (a task's id is its mapping key, not a field)."""
    return [name for name in model.model_fields if not (model is Task and name == "id")]


def _unwrap(tp: Any) -> Any:
    """Strip ``Annotated`` and ``X | None`` to reach the type that matters for a loc."""
    while True:
        origin = typing.get_origin(tp)
        if origin is Annotated:
            tp = typing.get_args(tp)[0]
        elif origin in (Union, types.UnionType):
            args = [a for a in typing.get_args(tp) if a is not type(None)]
            if len(args) != 1:
                return tp
            tp = args[0]
        else:
            return tp


def _model_at(root: type[BaseModel], loc: _Loc) -> type[BaseModel] | None:
    """The model class validating the value at ``loc`` below ``root`` (None if no model)."""
    tp: Any = root
    for part in loc:
        tp = _unwrap(tp)
        origin = typing.get_origin(tp)
        if isinstance(tp, type) and issubclass(tp, BaseModel):
            field = tp.model_fields.get(str(part))
            if field is None:
                return None
            tp = field.annotation
        elif origin is dict:
            tp = typing.get_args(tp)[1]
        elif origin is list:
            tp = typing.get_args(tp)[0]
        else:
            return None
    tp = _unwrap(tp)
    return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None


def load_tasks(path: Path | str | None = None) -> TaskRegistry:
    """Read and validate a task file.

    Args:
        path: The file; :data:`DEFAULT_TASKS_PATH` (``<repo>/tasks.yaml``) when None.

    Returns:
        The registry, tasks in file order.

    Raises:
        TaskConfigError: for anything wrong with the file (unreadable, malformed YAML,
            duplicate keys, unsupported schema_version, unknown keys or names, wrong types,
            inconsistent settings), naming file, line and field. The first problem in file
            order is reported.
    """
    resolved = DEFAULT_TASKS_PATH if path is None else Path(os.fspath(path))
    return _Loader(resolved).load()
