"""Fixtures of the environment tests."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest


def equal(a: Any, b: Any) -> bool:
    """Deep equality of nested dicts/lists/arrays/floats, with NaN equal to NaN."""
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(equal(a[k], b[k]) for k in a)
    if isinstance(a, list | tuple):
        return len(a) == len(b) and all(equal(x, y) for x, y in zip(a, b, strict=True))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return bool(np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True))
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return bool(a == b)


@pytest.fixture
def deep_equal():
    """``equal(a, b)``: deep equality of nested containers with NaN == NaN."""
    return equal
