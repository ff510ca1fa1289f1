"""Tuning defaults: one validated YAML file per service under config/, loaded once.

Each service declares a pydantic params model (strict, extra fields forbidden) and loads its
section with ``load_params("wheel_gateway", WheelParams)``. Code holds no second copy of a default:
the YAML is the source, the model checks it. Overrides (tests, study presets) are passed as dicts.
"""

from __future__ import annotations

import json
import os
from functools import cache
from pathlib import Path
from typing import Annotated, Any, TypeVar

import yaml
from pydantic import BaseModel, ConfigDict, Field

REPO_ROOT = Path(__file__).resolve().parents[2]
CONFIG_DIR = REPO_ROOT / "config"

P = TypeVar("P", bound=BaseModel)

# Settings given on the command line (`--set nmpc.backend=acados`), as JSON in the environment so
# that every process of a run (pool workers, bus services) reads the same tuning.
SETTINGS_ENV = "MASC_CONFIG_SET"


def _file_config(name: str) -> dict[str, Any]:
    path = CONFIG_DIR / f"{name}.yaml"
    if not path.exists():
        raise FileNotFoundError(f"no tuning file {path}")
    with path.open() as fh:
        data = yaml.safe_load(fh) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: top level must be a mapping")
    return data


def settings() -> dict[str, Any]:
    """The command-line settings in force in this process ({file: {key: ...}})."""
    text = os.environ.get(SETTINGS_ENV, "")
    return json.loads(text) if text else {}


@cache
def raw_config(name: str) -> dict[str, Any]:
    """config/<name>.yaml with the command-line settings for it applied."""
    return merge_config(_file_config(name), settings().get(name, {}))


def parse_settings(items: list[str]) -> dict[str, Any]:
    """``FILE.KEY[.SUB...]=VALUE`` items -> {FILE: {KEY: ...}}; VALUE is read as YAML.

    Settings change values, they do not add keys: the file must exist and hold the key path, so a
    typo is an error here instead of a silently ignored setting (the params models still check
    the value when a service loads it)."""
    out: dict[str, Any] = {}
    for item in items:
        path, sep, text = item.partition("=")
        keys = path.strip().split(".")
        if not sep or len(keys) < 2 or not all(keys):
            raise ValueError(f"setting {item!r}: expected FILE.KEY=VALUE, e.g. nmpc.backend=acados")
        try:
            node: Any = _file_config(keys[0])
        except FileNotFoundError:
            raise ValueError(f"setting {item!r}: no tuning file config/{keys[0]}.yaml") from None
        for depth, k in enumerate(keys[1:], start=1):
            if not isinstance(node, dict) or k not in node:
                where = ".".join(keys[:depth])
                raise ValueError(f"setting {item!r}: {where} has no key {k!r}")
            node = node[k]
        try:
            value = yaml.safe_load(text)
        except yaml.YAMLError:
            raise ValueError(f"setting {item!r}: value {text!r} is not valid YAML") from None
        leaf: dict[str, Any] = {keys[-1]: value}
        for k in reversed(keys[:-1]):
            leaf = {k: leaf}
        out = merge_config(out, leaf)
    return out


def apply_settings(over: dict[str, Any]) -> None:
    """Put settings in force for this process and the processes it starts."""
    if not over:
        return
    os.environ[SETTINGS_ENV] = json.dumps(merge_config(settings(), over))
    raw_config.cache_clear()


def merge_config(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = merge_config(out[k], v)
        else:
            out[k] = v
    return out


def load_params(name: str, model: type[P], overrides: dict[str, Any] | None = None) -> P:
    """Load config/<name>.yaml into `model`, applying optional overrides.

    YAML is parsed in lax (python) mode so that ``1`` may fill a float; the model's own strictness
    (extra fields forbidden, finite floats, bounds) still applies.
    """
    data = merge_config(raw_config(name), overrides or {})
    return model.model_validate(data, strict=False)


class Params(BaseModel):
    """Base of every params model: unknown keys and non-finite numbers are errors."""

    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


# Field types shared by the params models (units are in the key names).
Pos = Annotated[float, Field(gt=0.0)]
NonNeg = Annotated[float, Field(ge=0.0)]
Frac = Annotated[float, Field(ge=0.0, le=1.0)]
