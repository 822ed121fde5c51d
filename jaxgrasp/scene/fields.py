"""Typed readers for parsed TOML values.

Each reader returns a clean Python or numpy value or raises one SceneError of the form
`<file>: <field path> = <value>: expected <what>`.
"""

import difflib
import json
import math
from pathlib import Path

import numpy as np

from jaxgrasp.errors import SceneError
from jaxgrasp.scene.rotations import normalize_quat, quat_from_rpy


def scene_label(source: Path | None) -> str:
    """How messages name the scene: its file as given, or `<scene>` for a dict."""
    return "<scene>" if source is None else str(source)


def show(value) -> str:
    """`value` as short TOML-like text."""
    if isinstance(value, bool):
        text = "true" if value else "false"
    elif isinstance(value, str):
        text = json.dumps(value)
    elif isinstance(value, list | tuple):
        text = "[" + ", ".join(show(v) for v in value) + "]"
    elif isinstance(value, dict):
        text = "{ " + ", ".join(f"{k} = {show(v)}" for k, v in value.items()) + " }"
    else:
        text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def closest(word: str, options) -> str:
    """` (did you mean 'x'?)` for the option closest to `word`, or '' if none is close."""
    match = difflib.get_close_matches(word, list(options), n=1)
    return f" (did you mean {match[0]!r}?)" if match else ""


def join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _is_number(value) -> bool:
    # bool is a subclass of int, but a TOML boolean is no number.
    return isinstance(value, int | float) and not isinstance(value, bool)


class Fields:
    """Readers that name the scene file (`label`) in their errors."""

    def __init__(self, label: str):
        self.label = label

    def error(self, path: str, value, expected: str) -> SceneError:
        return SceneError(f"{self.label}: {path} = {show(value)}: expected {expected}")

    def table(self, value, path: str, keys: dict[str, str], required=()) -> dict:
        """`value` as a dict with keys from `keys` (key -> what it holds) and all of `required`."""
        if not isinstance(value, dict):
            raise self.error(path or "<top level>", value, "a table")
        for key in value:
            if key not in keys:
                raise SceneError(
                    f"{self.label}: {join(path, key)}: unknown key{closest(key, keys)}; known keys: {', '.join(keys)}"
                )
        for key in required:
            if key not in value:
                raise SceneError(f"{self.label}: {join(path, key)} is missing: expected {keys[key]}")
        return value

    def tables(self, value, path: str) -> list[dict]:
        """A non-empty array of tables (`[[path]]`)."""
        if not isinstance(value, list) or not value or not all(isinstance(v, dict) for v in value):
            raise self.error(path, value, f"a non-empty array of tables ([[{path}]])")
        return value

    def string(self, value, path: str) -> str:
        if not isinstance(value, str) or not value.strip():
            raise self.error(path, value, "a non-empty string")
        return value

    def integer(self, value, path: str, expected: str, minimum: int | None = None, maximum: int | None = None) -> int:
        if not isinstance(value, int) or isinstance(value, bool):
            raise self.error(path, value, expected)
        if (minimum is not None and value < minimum) or (maximum is not None and value > maximum):
            raise self.error(path, value, expected)
        return value

    def number(self, value, path: str, positive: bool = False) -> float:
        expected = "a positive number" if positive else "a finite number"
        if not _is_number(value) or not math.isfinite(value) or (positive and value <= 0):
            raise self.error(path, value, expected)
        return float(value)

    def vector(self, value, path: str, length: int, positive: bool = False) -> np.ndarray:
        """A list of `length` finite (or positive) numbers, as a float64 array."""
        if not isinstance(value, list) or len(value) != length:
            raise self.error(path, value, f"a list of {length} numbers")
        return np.array([self.number(v, f"{path}[{i}]", positive) for i, v in enumerate(value)])

    def orientation(self, data: dict, path: str, rpy_key: str, quat_key: str) -> np.ndarray:
        """Unit quaternion from `rpy_key` or `quat_key` of `data`; identity if neither is given."""
        if rpy_key in data and quat_key in data:
            raise SceneError(
                f"{self.label}: {join(path, rpy_key)} and {join(path, quat_key)}: expected one of them, not both"
            )
        if rpy_key in data:
            return quat_from_rpy(self.vector(data[rpy_key], join(path, rpy_key), 3))
        if quat_key not in data:
            return np.array([1.0, 0.0, 0.0, 0.0])
        quat = self.vector(data[quat_key], join(path, quat_key), 4)
        scale = np.abs(quat).max()  # divided out first: the norm of [1e308, 1e308, 0, 0] overflows
        if scale < 1e-9:
            raise self.error(join(path, quat_key), data[quat_key], "a nonzero quaternion [w, x, y, z]")
        return normalize_quat(quat / scale)
