"""Reading the live view's controls (``web.panels.controls``): typed numbers, slider values,
and the request models' refusals in words."""

from __future__ import annotations

import re
from types import SimpleNamespace

import pytest

from exogait.sessions.requests import EpisodeParams, Weights
from exogait.web.panels.controls import Shown, requested, slider_value, typed_number


@pytest.mark.parametrize(
    ("typed", "integer", "expected"),
    [
        (" 7 ", True, 7),
        ("0.5", False, 0.5),
        ("1e-2", False, 0.01),
        ("", False, "rollouts K: give a number"),
        ("abc", False, "rollouts K: 'abc' is not a number"),
        ("1_0", True, "rollouts K: '1_0' is not a number"),  # float() would read 10
        ("\u0663", True, "is not a number"),  # an Arabic-Indic 3
        ("2.0", True, "rollouts K must be a whole number, got 2.0"),  # as the REST API
        ("1e400", False, "rollouts K must be finite"),
        ("11", True, "rollouts K must be in [2, 10], got 11"),
        ("7,5", False, 7.5),  # a decimal comma, as clinics in much of Europe write it
        ("-0,5", False, "rollouts K must be in [2, 10], got -0.5"),
        ("1,000", False, 1.0),  # (read as a decimal comma: no box here takes thousands)
        ("7,5", True, "rollouts K must be a whole number, got 7,5"),
        ("1,5,0", False, "rollouts K: '1,5,0' is not a number"),
        ("1.5,0", False, "rollouts K: '1.5,0' is not a number"),
    ],
)
def test_a_typed_number_is_a_plain_number_in_range(typed: str, integer: bool, expected) -> None:
    box = SimpleNamespace(value=typed)  # what a viser text box holds
    if isinstance(expected, str):
        with pytest.raises(ValueError, match=re.escape(expected)):
            typed_number(box, "rollouts K", 2, 10, integer=integer)
    else:
        assert typed_number(box, "rollouts K", 0, 10, integer=integer) == expected


def test_a_bound_left_open_says_so() -> None:
    for typed in ("0", "-1"):
        with pytest.raises(ValueError, match=re.escape(f"lambda must be in (0, 10], got {typed}")):
            typed_number(SimpleNamespace(value=typed), "lambda", 0.0, 10.0, low_open=True)


def test_a_slider_value_is_refused_outside_its_range() -> None:
    """The box beside a viser slider sends what is typed, beyond the slider's ends too."""
    k = SimpleNamespace(label="k", min=0.5, max=3.0, value=5.0)
    with pytest.raises(ValueError, match=re.escape("k must be in [0.5, 3], got 5")):
        slider_value(k)
    k.value = 3.0
    assert slider_value(k) == 3.0
    assert slider_value(SimpleNamespace(label="steps N", min=1, max=20, value=7)) == 7
    with pytest.raises(ValueError, match="steps N must be finite, got nan"):
        slider_value(SimpleNamespace(label="steps N", min=1, max=20, value=float("nan")))


def test_a_request_refused_says_so_in_the_validators_words() -> None:
    """What the request models refuse reads as the REST API's validators word it, not as
    pydantic's report (the model's name, the input, a web address)."""
    with pytest.raises(ValueError) as zero:
        requested(Weights, w1=0.0, w2=0.0, w3=0.0, w4=0.0)
    assert str(zero.value) == "weights w1, w2, w3, w4 must not all be zero"
    with pytest.raises(ValueError) as w4:
        requested(EpisodeParams, weights={"w1": 1.0, "w2": 0.0, "w3": 0.0})
    assert str(w4.value).startswith("w4 (joint work) is required with the per-metre cost")
    with pytest.raises(ValueError) as bound:
        requested(EpisodeParams, k=9.0)
    assert str(bound.value) == "k: Input should be less than or equal to 3"
    assert requested(EpisodeParams, n_steps=3) == EpisodeParams(n_steps=3)


def test_values_put_on_controls_say_when_a_control_moved_from_them() -> None:
    k = SimpleNamespace(label="k", min=0.5, max=3.0, step=0.01, value=1.7)
    fixed = SimpleNamespace(label="fixed-step baseline", value=False)
    shown = Shown(((k, 1.7), (fixed, False)), notes=())
    assert shown.still_shown()
    k.value = 1.704  # the browser rounds to the step: still the value put
    assert shown.still_shown()
    k.value = 1.72
    assert not shown.still_shown()
    k.value, fixed.value = 1.7, True
    assert not shown.still_shown()
