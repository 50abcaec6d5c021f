"""Reading the page's controls: numbers typed in text boxes, slider values, and the request
models of ``sessions.requests`` filled from them.

The page checks what it reads itself first, in words naming the control (``typed_number``,
``slider_value``); the request models then check it as the REST API does, and a refusal of
theirs is shown in the validator's own words too (``requested``).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Any, TypeVar

from pydantic import BaseModel, ValidationError

from exogait.models.checks import in_range

WHOLE = re.compile(r"[+-]?[0-9]+")
DECIMAL = re.compile(r"[+-]?([0-9]+\.?[0-9]*|\.[0-9]+)([eE][+-]?[0-9]+)?")
DECIMAL_COMMA = re.compile(r"[+-]?[0-9]+,[0-9]+")

Request = TypeVar("Request", bound=BaseModel)


def typed_number(
    handle: Any,
    label: str,
    low: float,
    high: float,
    *,
    integer: bool = False,
    low_open: bool = False,
) -> float:
    """The number typed in the text box ``handle``, within [low, high]; ``ValueError`` naming
    the box otherwise. Text boxes, not number inputs: a number input clamps what is typed to
    its range and sends nothing for an empty box or letters, so the page would go on with a
    value other than the one shown, without a word."""
    text = str(handle.value).strip()
    if not text:
        raise ValueError(f"{label}: give a number")
    # A decimal comma ("75,5") as much of Europe writes it; no box here takes thousands.
    number = text.replace(",", ".") if DECIMAL_COMMA.fullmatch(text) else text
    # Plain ASCII decimals only: Python's float() also takes "1_0" and other scripts' digits.
    if not (WHOLE if integer else DECIMAL).fullmatch(number):
        if integer and DECIMAL.fullmatch(number):
            raise ValueError(f"{label} must be a whole number, got {text}")
        raise ValueError(f"{label}: {text!r} is not a number")
    x = int(number) if integer else float(number)
    if low_open and x <= low:
        raise ValueError(f"{label} must be in ({low:g}, {high:g}], got {text}")
    return in_range(label, x, low, high)


def slider_value(handle: Any) -> float:
    """A slider's value, refused (``ValueError`` naming the slider) outside its range: the
    number box beside the slider takes whatever is typed and sends it as typed (the thumb
    stops at the end) until the box loses focus. (viser gives an integer slider, steps N,
    an integer, whatever was typed.)"""
    return in_range(handle.label, handle.value, handle.min, handle.max)


def ranged(handle: Any) -> bool:
    """Whether a control has a min and a max (a slider), not a checkbox."""
    return getattr(handle, "min", None) is not None and getattr(handle, "max", None) is not None


def shows(handle: Any, value: Any) -> bool:
    """Whether a control still shows ``value``: a slider within half its step of it (the
    browser may send the value back rounded to the step)."""
    if ranged(handle):
        return abs(float(handle.value) - float(value)) <= 0.5 * float(handle.step) + 1e-9
    return bool(handle.value == value)


@dataclass(frozen=True)
class Shown:
    """Values put on controls (a saved profile's, by the gait panel): each control with the
    value it shows, and notes where that is not the value saved."""

    values: tuple[tuple[Any, Any], ...]
    notes: tuple[str, ...]

    def still_shown(self) -> bool:
        """Whether the controls still show these values (none moved since)."""
        return all(shows(handle, value) for handle, value in self.values)


def requested(model: type[Request], **fields: Any) -> Request:
    """``model(**fields)``, a request model of ``sessions.requests``; ``ValueError`` in the
    validator's own words if it refuses them ("weights w1, w2, w3, w4 must not all be zero"), as
    the page shows them after "Cannot walk:": pydantic's own text names the model, the input
    and a web address, none of which a clinician can act on."""
    try:
        return model(**fields)
    except ValidationError as exc:
        error = exc.errors()[0]
        cause = error.get("ctx", {}).get("error")
        if isinstance(cause, ValueError):
            raise ValueError(str(cause)) from None
        # A bound of the request the page's own checks let through (they are the same
        # bounds today): named as the request names the field.
        where = ".".join(str(part) for part in error["loc"])
        raise ValueError(f"{where}: {error['msg']}" if where else error["msg"]) from None
