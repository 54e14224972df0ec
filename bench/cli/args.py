"""Argument types of the command line: each refuses a bad value with a message argparse prints as
one line naming the option."""

from __future__ import annotations

import argparse

import numpy as np


def _typed(conv, ok, want: str, why):
    """An argparse type: `conv(text)`, refused with one line unless `ok(value)`."""

    def parse(text: str):
        try:
            v = conv(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected {want}, got {text!r}") from None
        if not ok(v):
            raise argparse.ArgumentTypeError(why(v))
        return v

    return parse


positive_int = _typed(int, lambda v: v >= 2, "a whole number", lambda v: f"must be at least 2, got {v}")
positive_float = _typed(float, lambda v: v > 0, "a number", lambda v: f"must be positive, got {v}")
kappa = _typed(float, lambda v: 0 <= v <= 1, "a number in [0, 1]",
               lambda v: f"kappa must lie in [0, 1], got {v}")
# a boundary path speed
path_speed = _typed(float, lambda v: np.isfinite(v) and v >= 0, "a number >= 0",
                    lambda v: f"must be finite and >= 0, got {v}")


def limit_values(sign: float):
    """An argparse type: one number (every joint) or a comma-separated list (one per joint), each
    finite and of the given sign (upper limits > 0, lower limits < 0)."""

    def parse(text: str) -> list[float] | float:
        try:
            vals = [float(x) for x in text.split(",")]
        except ValueError:
            raise argparse.ArgumentTypeError(
                f"expected a number or comma-separated numbers, got {text!r}") from None
        if not all(np.isfinite(v) and v * sign > 0 for v in vals):
            raise argparse.ArgumentTypeError(
                f"must be finite and {'positive' if sign > 0 else 'negative'}, got {text!r}")
        return vals[0] if len(vals) == 1 else vals

    return parse



def csv_list(text, conv=str, option=""):
    """A comma-separated option value as a list (None when not given)."""
    if text is None:
        return None
    try:
        return [conv(x.strip()) for x in text.split(",") if x.strip()]
    except ValueError:
        raise ValueError(f"{option}: expected comma-separated {conv.__name__} values, "
                         f"got {text!r}") from None


def param_value(text: str):
    """An integer, a number, or else the text itself (e.g. idp's grid_schedule "8,4,2,1")."""
    for kind in (int, float):
        try:
            return kind(text)
        except ValueError:
            pass
    return text
