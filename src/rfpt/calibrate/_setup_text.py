"""The setup rule's scenario text: the input TOML with the picks set, comments kept
(``rfpt setup``, docs/robots.md §5)."""

from __future__ import annotations

import re
from typing import Any

from .._validate import ConfigError


def _toml_value(value: Any) -> str:
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    return repr(float(value))


def set_keys(text: str, table: str, values: dict[str, Any], note: str) -> str:
    """``text`` (a TOML document) with ``key = value`` set in ``[table]`` for every entry of
    ``values`` (an existing one-line assignment replaced, else added after the header), each
    line commented with ``note``; comments and everything else kept."""
    lines = text.splitlines()
    header = re.compile(r"^\s*\[\s*([^\]\s]+)\s*\]")
    start, end = None, len(lines)
    for i, line in enumerate(lines):
        m = header.match(line)
        if m and start is None and m.group(1) == table:
            start = i
        elif m and start is not None:
            end = i
            break
    if start is None:
        raise ConfigError(table, "a table of the scenario file", "missing")
    for key, value in values.items():
        new = f"{key} = {_toml_value(value)}  # {note}"
        pat = re.compile(rf"^\s*{re.escape(key)}\s*=")
        for i in range(start + 1, end):
            if pat.match(lines[i]):
                stop = i
                if lines[i].count("[") > lines[i].count("]"):  # a value over several lines
                    while stop + 1 < end and "]" not in lines[stop]:
                        stop += 1
                lines[i:stop + 1] = [new]
                end -= stop - i
                break
        else:
            lines.insert(start + 1, new)
            end += 1
    return "\n".join(lines) + "\n"


def setup_text(result: Any, source_text: str) -> str:
    """The scenario text with the rule's picks (``[controller]`` variant, lambda, tau,
    tau_acc; ``[plant]`` torque_limit for a MuJoCo plant, the plant kind that takes one)."""
    import tomllib

    note = "rfpt setup"
    text = set_keys(source_text, "controller", {
        "variant": result.variant, "lambda": result.lambda_, "tau": result.tau,
        "tau_acc": result.tau_acc}, note)
    if tomllib.loads(source_text).get("plant", {}).get("kind") != "mujoco":
        return text
    return set_keys(text, "plant", {"torque_limit": result.torque_limit}, note)
