"""Command-line flags generated from the pydantic models, so that the command line never re-types
the contract: a field's flag (``--bias-m`` for ``bias_m``), its type, its choices (from a
``Literal``), its default and its help (the field's description) all come from the model.

    add_model_args(parser, TrialConfig, exclude={"t0_mono_ns"})
    cfg = TrialConfig(**model_values(namespace, TrialConfig))
"""

from __future__ import annotations

import argparse
import json
import types
import typing
from collections.abc import Iterable
from typing import Any, Literal, get_args, get_origin

from pydantic import BaseModel
from pydantic_core import PydanticUndefined


def _base(annotation: Any) -> Any:
    """The annotation without Annotated[...] and without `| None`."""
    origin = get_origin(annotation)
    if origin is typing.Annotated:
        return _base(get_args(annotation)[0])
    if origin in (typing.Union, types.UnionType):
        args = [a for a in get_args(annotation) if a is not type(None)]
        if len(args) == 1:
            return _base(args[0])
    return annotation


def _literal(annotation: Any) -> list[str] | None:
    a = _base(annotation)
    if get_origin(a) is Literal:
        return [str(x) for x in get_args(a)]
    return None


def flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def add_model_args(
    parser: argparse.ArgumentParser | argparse._ArgumentGroup,
    model: type[BaseModel],
    include: Iterable[str] | None = None,
    exclude: Iterable[str] = (),
    defaults: dict[str, Any] | None = None,
    suppress_defaults: bool = False,
) -> None:
    """One flag per field of `model` (in field order). `defaults` replace the model's;
    `suppress_defaults` leaves unset flags out of the namespace (overrides of another source,
    e.g. a study's settings)."""
    keep = set(include) if include is not None else None
    skip = set(exclude)
    defaults = defaults or {}
    for name, f in model.model_fields.items():
        if name in skip or (keep is not None and name not in keep):
            continue
        default = defaults.get(name, f.default if f.default is not PydanticUndefined else None)
        if f.default_factory is not None and name not in defaults:
            default = f.default_factory()  # type: ignore[call-arg]
        kw: dict[str, Any] = {"dest": name, "help": f.description or ""}
        if suppress_defaults:
            kw["default"] = argparse.SUPPRESS
        else:
            kw["default"] = default
        base = _base(f.annotation)
        choices = _literal(f.annotation)
        if base is bool:
            parser.add_argument(flag(name), action=argparse.BooleanOptionalAction, **kw)
            continue
        if isinstance(base, type) and issubclass(base, BaseModel):
            kw["type"] = json.loads  # a nested model: its fields as one JSON object
            kw["metavar"] = "JSON"
            parser.add_argument(flag(name), **kw)
            continue
        if get_origin(base) is list:
            item = get_args(base)[0]
            opts = _literal(item)
            kw["type"] = _list_of(opts)
            kw["metavar"] = ",".join(opts) if opts else "A,B"
            parser.add_argument(flag(name), **kw)
            continue
        if choices is not None:
            kw["choices"] = choices
        elif base in (int, float):
            kw["type"] = base
        if kw["help"] and not suppress_defaults and default not in (None, "", []):
            kw["help"] += f" (default {default})"
        parser.add_argument(flag(name), **kw)


def _list_of(choices: list[str] | None) -> Any:
    def parse(text: str) -> list[str]:
        items = [s.strip() for s in text.split(",") if s.strip()]
        bad = [s for s in items if choices is not None and s not in choices]
        if bad:
            raise argparse.ArgumentTypeError(f"{bad}: choose from {choices}")
        return items

    return parse


def model_values(ns: argparse.Namespace, model: type[BaseModel]) -> dict[str, Any]:
    """The values of `model`'s fields found in the namespace (None values left out)."""
    return {k: v for k, v in vars(ns).items() if k in model.model_fields and v is not None}


def choices_of(model: type[BaseModel], field: str) -> list[str]:
    """The Literal choices of one field (for a flag that overrides it elsewhere)."""
    c = _literal(model.model_fields[field].annotation)
    if c is None:
        raise TypeError(f"{model.__name__}.{field} has no choices")
    return c
