"""The type, range and unit of every :class:`~sslviz.engine.config.EngineConfig` field, and
the check that reads them: one line per problem, naming the field, the value and what is
allowed."""

from __future__ import annotations

import difflib
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

# numpy is imported in the three functions that need it: ``sslviz --help`` reads the modes
# and stages from engine.config through this module, and numpy was 0.1-0.5 s of its 1 s.

# Tolerance of "a whole number" for values that come out of a division (360 / step, 1 / step).
WHOLE_TOLERANCE = 1e-9


def did_you_mean(name: str, known: Iterable[str], template: str = "{}") -> str:
    """``' (did you mean x?)'`` for the closest of ``known`` to ``name`` (written as
    ``template.format(x)``), else ``""``."""
    close = difflib.get_close_matches(name, list(known), n=1, cutoff=0.6)
    return f" (did you mean {template.format(close[0])}?)" if close else ""


def show(value: Any) -> str:
    """A value as the message prints it: TOML-like (``true``, ``nan``, ``"x"``, ``[1, 2]``)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return '"' + value.encode("unicode_escape").decode("ascii").replace('"', '\\"') + '"'
    import numpy as np

    if isinstance(value, int | float | np.integer | np.floating):
        return repr(float(value)) if isinstance(value, float) else str(value)
    if isinstance(value, list | tuple):
        return "[" + ", ".join(show(v) for v in value) + "]"
    return type(value).__name__


def is_int(value: Any) -> bool:
    """A whole number given as one: ``256``, not ``256.0`` or ``True``."""
    import numpy as np

    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def is_finite(value: Any) -> bool:
    """A finite int or float (booleans are not numbers)."""
    import numpy as np

    return (
        isinstance(value, int | float | np.integer | np.floating)
        and not isinstance(value, bool)
        and math.isfinite(float(value))
    )


def is_whole(x: float) -> bool:
    """``x`` is a whole number up to rounding (``360 / 0.1`` is); never for inf or nan."""
    return math.isfinite(x) and abs(x - round(x)) <= WHOLE_TOLERANCE * max(1.0, abs(x))


@dataclass(frozen=True)
class Rule:
    """What one field may hold. ``low``/``high`` are numbers or the name of another field
    (its value is the bound); ``open_low``/``open_high`` exclude the bound itself. ``none``:
    what None means, for fields that may be None (empty: None is not allowed). TOML has no
    null, so in a file such a field is ``false`` for None ("off"); ``true`` is an error."""

    kind: Literal["int", "float", "bool", "choice", "band"]
    unit: str = ""
    low: float | str | None = None
    high: float | str | None = None
    open_low: bool = False
    open_high: bool = False
    choices: tuple[str, ...] = ()
    none: str = ""


def _bound(bound: float | str | None, values: Mapping[str, Any]) -> float | None:
    if isinstance(bound, str):
        other = values[bound]
        return float(other) if is_finite(other) else None
    return bound


def _range_text(rule: Rule, values: Mapping[str, Any]) -> str:
    low, high = _bound(rule.low, values), _bound(rule.high, values)
    fmt = (lambda x: str(int(x))) if rule.kind == "int" else (lambda x: f"{x:g}")
    unit = f" {rule.unit}" if rule.unit else ""
    if low is not None and high is not None:
        if rule.kind == "int":
            text = f"in {fmt(low)}..{fmt(high)}"
        else:
            left, right = "(" if rule.open_low else "[", ")" if rule.open_high else "]"
            text = f"in {left}{fmt(low)}, {fmt(high)}{right}"
    elif low is not None:
        text = f"{'>' if rule.open_low else '>='} {fmt(low)}"
    elif high is not None:
        text = f"{'<' if rule.open_high else '<='} {fmt(high)}"
    else:
        return f"of {rule.unit}" if rule.unit else "(any value)"
    text += unit
    named = [b for b in (rule.low, rule.high) if isinstance(b, str)]
    if named:
        text += f" ({', '.join(f'{n} = {show(values[n])}' for n in named)})"
    return text


def _in_range(x: float, rule: Rule, values: Mapping[str, Any]) -> bool:
    low, high = _bound(rule.low, values), _bound(rule.high, values)
    if low is not None and (x <= low if rule.open_low else x < low):
        return False
    return not (high is not None and (x >= high if rule.open_high else x > high))


def check_field(name: str, value: Any, rule: Rule, values: Mapping[str, Any]) -> str | None:
    """The problem with ``name = value`` under ``rule`` (``values``: the other fields), or None."""
    head = f"{name} = {show(value)}"
    if value is None:
        if rule.none:
            return None
        return f"{name} must be given (None is not allowed)"
    if rule.kind == "bool":
        return None if isinstance(value, bool) else f"{head} must be true or false"
    if rule.kind == "choice":
        if isinstance(value, str) and value in rule.choices:
            return None
        allowed = ", ".join(show(c) for c in rule.choices)
        hint = did_you_mean(value, rule.choices, '"{}"') if isinstance(value, str) else ""
        return f"{head} must be one of {allowed}{hint}"
    or_none = f" (or false: {rule.none})" if rule.none else ""
    if rule.kind == "band":
        return _check_band(head, value, rule, values, or_none)
    if rule.kind == "int":
        ok = is_int(value) and _in_range(int(value), rule, values)  # exact, however large
        what = "a whole number"
    else:
        ok = is_finite(value) and _in_range(float(value), rule, values)
        what = "a finite number"
    if ok:
        return None
    return f"{head} must be {what} {_range_text(rule, values)}{or_none}"


def _check_band(
    head: str, value: Any, rule: Rule, values: Mapping[str, Any], or_none: str
) -> str | None:
    """``rule.high`` names the sample rate: the band ends at or below Nyquist."""
    rate = _bound(rule.high, values)
    nyquist = rate / 2 if rate is not None else None
    good = (
        isinstance(value, Sequence)
        and not isinstance(value, str)
        and len(value) == 2
        and all(is_finite(v) for v in value)
        and 0 <= float(value[0]) < float(value[1])
        and (nyquist is None or float(value[1]) <= nyquist)
    )
    if good:
        return None
    limit = f" <= {nyquist:g} {rule.unit} (half of {rule.high} = {rate:g})" if nyquist else ""
    return f"{head} must be [low, high] {rule.unit}, finite, with 0 <= low < high{limit}{or_none}"
