"""The robot description: a TOML file of physical and control parameters, in SI units.

The shipped ``reference_arm.toml`` is the default; a user file given with ``--config`` is
merged over it key by key, then ``--set section.key=value`` overrides apply. Values are
TOML literals (``--set control.substeps=8``, ``--set 'experiments.setpoint.load_windows=[[1,2]]'``).

>>> d = load()
>>> d["pneumatics"]["bias_pressure"]
300000.0
>>> apply_overrides(d, ["pneumatics.bias_pressure=2.5e5"])["pneumatics"]["bias_pressure"]
250000.0
"""

from __future__ import annotations

import copy
import math
import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

Description = dict[str, Any]


def _default_text() -> str:
    return resources.files("pneumarm").joinpath("data/reference_arm.toml").read_text()


def _merge(base: dict, extra: dict, path: str = "") -> dict:
    for key, value in extra.items():
        where = f"{path}{key}"
        if key not in base:
            raise ValueError(f"unknown parameter {where!r} (not in the reference description)")
        if isinstance(base[key], dict):
            if not isinstance(value, dict):
                raise ValueError(f"parameter {where!r} must be a table, got {value!r}")
            _merge(base[key], value, where + ".")
        else:
            base[key] = value
    return base


def _check_finite(value: Any, where: str) -> None:
    if isinstance(value, dict):
        for k, v in value.items():
            _check_finite(v, f"{where}.{k}" if where else k)
    elif isinstance(value, list):
        for i, v in enumerate(value):
            _check_finite(v, f"{where}[{i}]")
    elif isinstance(value, float) and not math.isfinite(value):
        raise ValueError(f"invalid {where} = {value}: must be finite")


#: Shipped configs that ``--config NAME`` finds by name.
PRESETS = {"accurate": "data/gains_accurate.toml"}


def load(config: str | Path | None = None, overrides: list[str] | None = None) -> Description:
    """The reference description, with ``config`` (a TOML file, or a name of :data:`PRESETS`)
    merged over it and ``overrides`` applied."""
    desc = tomllib.loads(_default_text())
    if config is not None:
        path = Path(config)
        if not path.is_file() and str(config) in PRESETS:
            path = Path(str(resources.files("pneumarm").joinpath(PRESETS[str(config)])))
        if not path.is_file():
            raise ValueError(f"config file {str(path)!r} does not exist (presets: {', '.join(PRESETS)})")
        try:
            user = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"config file {str(path)!r} is not valid TOML: {exc}") from None
        _merge(desc, user)
    desc = apply_overrides(desc, overrides or [])
    _check_finite(desc, "")
    return desc


def apply_overrides(desc: Description, overrides: list[str]) -> Description:
    """A copy of ``desc`` with each ``dotted.key=toml_value`` applied."""
    out = copy.deepcopy(desc)
    for item in overrides:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise ValueError(f"override {item!r} must look like section.key=value")
        try:
            value = tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            value = text
        *parents, leaf = key.strip().split(".")
        node = out
        for p in parents:
            if not isinstance(node.get(p), dict):
                raise ValueError(f"unknown parameter {key!r}")
            node = node[p]
        if leaf not in node or isinstance(node[leaf], dict):
            raise ValueError(f"unknown parameter {key!r}")
        old = node[leaf]
        if isinstance(old, (int, float)) and not isinstance(old, bool):
            if not isinstance(value, (int, float)) or isinstance(value, bool):
                raise ValueError(f"parameter {key!r} must be a number, got {text!r}")
            value = type(old)(value) if isinstance(old, float) else value
        _check_finite(value, key)
        node[leaf] = value
    return out
