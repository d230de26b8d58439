"""The one place where parameter models are defined and validated.

Every parameter set of abslab (plant, actuator, sensor, learning law, controller) is a
:class:`ParamModel`: a frozen pydantic model whose fields carry the default, the range and the
unit.  Scenario files are validated against these models, and the runtime constructors
(``Relay(...)``, ``LearningLaw(...)``, ``Hydraulic(...)``) validate through the same models,
so a range or a default is written exactly once.  Errors are :class:`ConfigError` naming the
field, its value and the allowed range.

This module sits at the bottom of the package: it imports nothing of abslab but the errors.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any, ClassVar, TypeVar, get_args, get_type_hints

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError

from abslab.errors import ConfigError


class ParamModel(BaseModel):
    """Base of all parameter models: frozen, no unknown keys, no implicit type conversion.

    No float field accepts NaN or ±inf (a missing limit is ``None``, never inf).

    Constructing one from Python (``LearningLaw(alpha=-1)``) raises :class:`ConfigError`
    naming ``error_prefix.field``, its value and the range; validating a scenario reports the
    field's full path in the scenario instead.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)
    error_prefix: ClassVar[str] = ""

    def __init__(self, **data: Any) -> None:
        try:
            super().__init__(**{k: _plain(v) for k, v in data.items()})
        except ValidationError as exc:
            raise ConfigError(
                format_validation_error(exc, prefix=self.error_prefix, model=type(self))
            ) from None

    # Tell pydantic that this __init__ only wraps its own: validating a scenario then builds
    # the nested models directly, so their errors keep the field's full path.
    __init__.__pydantic_base_init__ = True  # type: ignore[attr-defined]


M = TypeVar("M", bound=BaseModel)


def _plain(v: Any) -> Any:
    """NumPy scalars as Python scalars (strict validation rejects np.int64 for an int)."""
    if isinstance(v, np.generic):
        return v.item()
    return v


def validated(model: type[M], data: dict[str, Any], prefix: str) -> M:
    """``model`` validated from ``data``; a :class:`ConfigError` naming ``prefix.field`` else."""
    try:
        return model.model_validate({k: _plain(v) for k, v in data.items()})
    except ValidationError as exc:
        raise ConfigError(format_validation_error(exc, prefix=prefix, model=model)) from None


def _submodels(annotation: Any) -> list[type[BaseModel]]:
    """The pydantic models an annotation can hold (through Optional, unions, Annotated)."""
    if isinstance(annotation, type) and issubclass(annotation, BaseModel):
        return [annotation]
    out: list[type[BaseModel]] = []
    for a in get_args(annotation):
        out += _submodels(a)
    return out


def _tag_of(model: type[BaseModel]) -> tuple[Any, ...]:
    f = model.model_fields.get("kind")
    return get_args(f.annotation) if f is not None and f.annotation is not None else ()


def _models_at(model: type[BaseModel], loc: tuple[Any, ...]) -> list[type[BaseModel]]:
    """The sub-models a value at ``loc`` can be (several for a union), if resolvable."""
    cands: list[type[BaseModel]] = [model]
    for part in loc:
        if isinstance(part, int):
            continue
        if len(cands) > 1:  # the tag of a discriminated union, e.g. controller.pid
            match = [m for m in cands if part in _tag_of(m)]
            if match:
                cands = match[:1]
                continue
        cur = cands[0]
        if part not in cur.model_fields:
            return []
        cands = _submodels(cur.model_fields[part].annotation)
        if not cands:
            return []
    return cands


def _without_tags(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> tuple[Any, ...]:
    """``loc`` without the tags pydantic puts in a discriminated union's path.

    An error in ``controller.kp`` of a neuro-fuzzy controller comes located at
    ``('controller', 'neurofuzzy', 'kp')``; the user wrote ``controller.kp``.  Where the
    path cannot be followed through the models, the rest of it is kept as it is.
    """
    if model is None:
        return loc
    out: list[Any] = []
    cands: list[type[BaseModel]] = [model]
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out.append(part)
            continue
        if len(cands) > 1:
            match = [m for m in cands if part in _tag_of(m)]
            if match:
                cands = match[:1]
                continue  # the tag: not a key of the file
        if not cands or part not in cands[0].model_fields:
            return (*out, *loc[i:])
        out.append(part)
        cands = _submodels(cands[0].model_fields[part].annotation)
    return tuple(out)


def _allowed_keys(model: type[BaseModel], loc: tuple[Any, ...]) -> list[str] | None:
    """Field names of the sub-model at ``loc`` (the parent of an unknown key), if resolvable."""
    cands = _models_at(model, loc)
    return sorted(cands[0].model_fields) if cands else None


def _union_tags(model: type[BaseModel] | None, loc: tuple[Any, ...]) -> str:
    """The ``kind`` tags a discriminated union at ``loc`` accepts, quoted and joined."""
    cands = _models_at(model, loc) if model is not None else []
    return ", ".join(repr(t) for m in cands for t in _tag_of(m))


def _dotted(loc: tuple[Any, ...], prefix: str = "") -> str:
    """A field's path: ``a.b[2].c``; a key that is no identifier is quoted (``a.'x y'``)."""
    out = prefix
    for p in loc:
        if isinstance(p, int):
            out += f"[{p}]"
        else:
            name = p if isinstance(p, str) and p.isascii() and p.isidentifier() else repr(p)
            out += f".{name}" if out else name
    return out


def format_validation_error(
    exc: ValidationError, *, prefix: str = "", model: type[BaseModel] | None = None
) -> str:
    """One line per problem: ``field = value: what is allowed``.

    A value that no branch of a plain union accepts (``float | int | str | bool``) is one
    line naming what it may be, not one per branch (a study's value error came four times).
    """
    lines = []
    for err in _merge_union_branches(exc.errors()):
        loc = tuple(err["loc"])
        path = _dotted(_without_tags(model, loc), prefix)
        if err["type"] == "extra_forbidden":
            allowed = _allowed_keys(model, loc[:-1]) if model is not None else None
            hint = f"; allowed keys: {', '.join(allowed)}" if allowed else ""
            lines.append(f"{path}: unknown key{hint}")
        elif err["type"] == "missing":
            lines.append(f"{path}: required field is missing")
        elif err["type"] == "union_tag_not_found":
            lines.append(f"{path}.kind: required field is missing; one of "
                         f"{_union_tags(model, loc)}")
        elif err["type"] == "union_tag_invalid":
            ctx = err.get("ctx", {})
            lines.append(f"{path}.kind = {ctx.get('tag')!r}: unknown; one of "
                         f"{ctx.get('expected_tags', '')}")
        else:
            msg = err["msg"].removeprefix("Value error, ")
            head = msg.split(":")[0]
            if " = " in head and path and head.split(" = ")[0] == _dotted(loc[-1:]):
                # a field validator's message names the field its path ends with
                lines.append(f"{path.rpartition('.')[0]}.{msg}" if "." in path else msg)
            elif " = " in head:
                # a model validator's message names its field relative to the model
                field = head.split(" = ")[0]
                nested = path and field.isidentifier() and not msg.startswith(path)
                lines.append(f"{path}.{msg}" if nested else msg)
            elif msg.startswith(f"{path.split('.')[-1]} = "):
                lines.append(msg)
            else:
                lines.append(f"{path} = {err.get('input')!r}: {msg}")
    what = "study" if prefix == "study" else "scenario"
    return f"invalid {what}:\n  " + "\n  ".join(lines) if len(lines) > 1 else lines[0]


#: What a union branch's type error says the value may be (:func:`_merge_union_branches`).
_BRANCH_KINDS = {"float_type": "a number", "float_parsing": "a number",
                 "int_type": "an integer", "int_parsing": "an integer",
                 "int_from_float": "an integer", "string_type": "a string",
                 "bool_type": "a boolean", "bool_parsing": "a boolean",
                 "dict_type": "a table", "list_type": "a list", "none_required": "none"}


#: The location labels pydantic gives the branches of a plain union (besides ``list[...]``
#: and ``dict[...]``).
_BRANCH_LABELS = frozenset({"float", "int", "str", "bool", "none"})


def _merge_union_branches(errors: list[Any]) -> list[Any]:
    """``errors`` with the branch errors of one plain-union value merged into one.

    Pydantic reports a value that fits no branch of ``float | int | str`` once per branch,
    each with the branch's type name appended to its location.  Consecutive type errors of
    one value whose locations differ only in that last element become one error of type
    ``union_branches`` whose message lists what the value may be.
    """
    def branch(e: Any) -> bool:  # a type error of one branch: its location ends in the type
        loc = tuple(e["loc"])
        return (e["type"] in _BRANCH_KINDS and len(loc) >= 2 and isinstance(loc[-1], str)
                and (loc[-1] in _BRANCH_LABELS or "[" in loc[-1]))

    out: list[Any] = []
    i = 0
    while i < len(errors):
        err = errors[i]
        j = i
        while (j + 1 < len(errors) and branch(err) and branch(errors[j + 1])
               and tuple(errors[j + 1]["loc"])[:-1] == tuple(err["loc"])[:-1]
               and tuple(errors[j + 1]["loc"])[-1] not in
               {tuple(e["loc"])[-1] for e in errors[i:j + 1]}):
            j += 1
        if j == i:
            out.append(err)
        else:
            kinds = list(dict.fromkeys(_BRANCH_KINDS[e["type"]] for e in errors[i:j + 1]))
            allowed = (", ".join(kinds[:-1]) + f" or {kinds[-1]}") if len(kinds) > 1 else kinds[0]
            out.append({"type": "union_branches", "loc": tuple(err["loc"])[:-1],
                        "msg": f"must be {allowed}", "input": err.get("input")})
        i = j + 1
    return out


S = TypeVar("S", bound=tuple[Any, ...])

_CASTS: dict[Any, Any] = {float: float, int: int, bool: bool}


def kernel_struct(struct: type[S], model: BaseModel, *, omit: Iterable[str] = (),
                  **derived: Any) -> S:
    """The compiled core's ``struct`` (a ``NamedTuple``) filled **by field name** from ``model``.

    Each field of ``struct`` takes ``derived[name]`` if given, else ``model``'s field of
    that name.  Every field of ``model`` must reach the struct, be overridden by ``derived``
    or be listed in ``omit`` (used elsewhere, or only to derive others), so that a field
    added to a parameter model cannot silently miss the compiled code.  Floats, ints and
    bools are converted to the struct's annotated type (numba types the struct by them).
    Filling by name means a swapped pair of floats cannot compile and run.

    Raises
    ------
    TypeError
        A struct field that neither ``model`` nor ``derived`` gives, a ``derived`` or
        ``omit`` name the struct or model does not have, or a model field left unused.
    """
    fields: tuple[str, ...] = struct._fields  # type: ignore[attr-defined]
    hints = get_type_hints(struct)
    model_fields = set(type(model).model_fields)
    omitted = set(omit)
    where = f"{struct.__name__} from {type(model).__name__}"
    unknown = sorted(set(derived) - set(fields))
    if unknown:
        raise TypeError(f"{where}: derived {unknown} are not fields of {struct.__name__}")
    bad_omit = sorted(omitted - model_fields)
    if bad_omit:
        raise TypeError(f"{where}: omit {bad_omit} are not fields of {type(model).__name__}")
    unused = sorted(model_fields - set(fields) - omitted)
    if unused:
        raise TypeError(f"{where}: model fields {unused} reach no struct field; map them "
                        "(a derived value) or list them in omit")
    values: dict[str, Any] = {}
    for f in fields:
        if f in derived:
            v = derived[f]
        elif f in model_fields and f not in omitted:
            v = getattr(model, f)
        else:
            raise TypeError(f"{where}: struct field {f!r} is given by neither the model nor "
                            "a derived value")
        cast = _CASTS.get(hints.get(f))
        values[f] = cast(v) if cast is not None else v
    return struct(**values)


def named_set(sets: dict[str, M], name: str, overrides: dict[str, Any], what: str) -> M:
    """Parameter set ``name`` of ``sets`` with field ``overrides``, validated.

    Raises :class:`ConfigError` naming an unknown set (with the known ones) or the overridden
    field, its value and the allowed range.
    """
    if name not in sets:
        raise ConfigError(
            f"plant.params = {name!r}: unknown {what} parameter set; known: {', '.join(sets)}"
        )
    base = sets[name]
    return validated(type(base), base.model_dump() | overrides, "plant.overrides")


#: The largest scenario, study or network file read [bytes]: a real one is a few kB.
MAX_FILE_BYTES = 1 << 20


def check_regular_file(p: Path, what: str) -> None:
    """Refuse to read ``p`` unless it is a regular file of at most :data:`MAX_FILE_BYTES`.

    A FIFO blocked the read for ever, and ``/dev/zero`` (or a link to ``/dev/urandom``) was
    read until memory ran out.  A missing file is left to the reader's own message.
    """
    import stat

    try:
        st = p.stat()  # follows links: a link to a device is the device
    except FileNotFoundError:
        return
    except OSError as exc:
        raise ConfigError(f"{what} {p}: cannot be read: {exc.strerror}") from None
    if not stat.S_ISREG(st.st_mode):
        raise ConfigError(f"{what} {p}: not a regular file (a device, FIFO or socket)")
    if st.st_size > MAX_FILE_BYTES:
        raise ConfigError(f"{what} {p}: {st.st_size:,} bytes, above the limit of "
                          f"{MAX_FILE_BYTES:,}")


def check_unique(items: list[str], where: Callable[[int], str]) -> None:
    """A :class:`ValueError` for the first item given twice, named by ``where(index)``.

    ``where(1)`` is the field's name in the message: ``bases[1] = 'paper': appears twice
    (first as item 0); give each once``.
    """
    first: dict[str, int] = {}
    for i, item in enumerate(items):
        if item in first:
            raise ValueError(f"{where(i)} = {item!r}: appears twice (first as item "
                             f"{first[item]}); give each once")
        first[item] = i


def names_of(value: str | Iterable[str]) -> list[str]:
    """A name or names as a list: one string is one name.

    ``compare(tests="stop-20-dry-asphalt")`` was iterated into its letters and refused as
    ``test = 's'``.
    """
    return [value] if isinstance(value, str) else list(value)
