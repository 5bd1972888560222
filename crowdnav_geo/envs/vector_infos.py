"""Batch the sub-envs' info dicts the way Gymnasium's vector envs do, in one pass per key.

``VectorEnv._add_info`` walks every key of every sub-env's info and writes one array element
at a time, which at 16 sub-envs and about 15 keys costs more than a 20-pedestrian forecast
batch. :func:`batch_infos` gives the same dict (same keys in the same order, same ``_key``
masks, same dtypes and values, nested dicts batched recursively) with one array per key
filled at once. Anything it does not handle identically (``final_obs``, keys that start with
``_``, a key that is a dict in one sub-env and not in another) goes through Gymnasium's own
code.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

#: Python types that Gymnasium batches into a numeric array of the same type.
_SCALAR_TYPES = (int, float, bool)

#: Gymnasium's per-env adder: ``(vector_infos, env_info, env_num) -> vector_infos``.
AddInfo = Callable[[dict[str, Any], dict[str, Any], int], dict[str, Any]]


def batch_infos(infos: Sequence[dict[str, Any]], add_info: AddInfo) -> dict[str, Any]:
    """The vector info of sub-env infos ``infos`` (sub-env ``i`` = ``infos[i]``).

    Args:
        infos: One info dict per sub-env, in sub-env order.
        add_info: The vector env's ``_add_info``, used where the fast path could differ.

    Returns:
        What folding ``add_info`` over ``infos`` from ``{}`` returns.
    """
    batched = _batch(infos, len(infos))
    if batched is not None:
        return batched
    vector_infos: dict[str, Any] = {}
    for i, info in enumerate(infos):
        vector_infos = add_info(vector_infos, info, i)
    return vector_infos


def _batch(infos: Sequence[dict[str, Any]], num_envs: int) -> dict[str, Any] | None:
    """The fast path, or None where it might not match Gymnasium exactly."""
    first = list(infos[0]) if len(infos) == num_envs else None
    uniform = first is not None and all(list(info) == first for info in infos)  # every step
    keys: dict[str, None] = {}  # insertion-ordered union: Gymnasium's key order
    for info in infos[:1] if uniform else infos:
        keys.update(dict.fromkeys(info))
    out: dict[str, Any] = {}
    for key in keys:
        if key == "final_obs" or key.startswith("_"):
            return None
        rows: list[int] | slice
        if uniform:
            rows, values = ALL, [info[key] for info in infos]
        else:
            rows = [i for i, info in enumerate(infos) if key in info]
            values = [infos[i][key] for i in rows]
        nested = [isinstance(v, dict) for v in values]
        if any(nested):
            if not all(nested):
                return None
            inner = _batch([info.get(key, {}) for info in infos], num_envs)
            if inner is None:
                return None
            out[key] = inner
        else:
            out[key] = _column(values, rows, num_envs)
        mask = np.zeros(num_envs, dtype=np.bool_)
        mask[rows] = True
        out[f"_{key}"] = mask
    return out


#: ``rows`` of :func:`_column` when every sub-env has the key.
ALL = slice(None)


def _column(values: list[Any], rows: list[int] | slice, num_envs: int) -> np.ndarray:
    """One key's array ``[num_envs, ...]``, typed by its first value as Gymnasium types it."""
    first = values[0]
    kind = type(first)
    if kind in _SCALAR_TYPES or issubclass(kind, np.number):
        if all(type(v) is kind for v in values):  # one cast of the same-typed values
            if rows is ALL:
                return np.array(values, dtype=kind)
            array = np.zeros(num_envs, dtype=kind)
            array[rows] = values
            return array
        array = np.zeros(num_envs, dtype=kind)
    elif isinstance(first, np.ndarray):
        array = np.zeros((num_envs, *first.shape), dtype=first.dtype)
    else:
        array = np.full(num_envs, fill_value=None, dtype=object)
    indices = range(num_envs) if isinstance(rows, slice) else rows
    for row, value in zip(indices, values, strict=True):
        array[row] = value
    return array
