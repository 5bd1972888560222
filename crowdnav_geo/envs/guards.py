"""Last-line checks that no NaN or inf leaves an environment (forecasts and observations).

The simulation raises on a non-finite body state itself; these catch what is computed from it
(a forecaster whose output overflowed, an observation built from it), so a non-finite value is
never returned to a learner: a :class:`~crowdnav_geo.errors.SimulationError` names what, which
body and which step instead. Each check is one sum per array in the common (finite) case.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from crowdnav_geo.envs.forecasting import HumanForecast
from crowdnav_geo.errors import SimulationError


def _finite(array: np.ndarray) -> bool:
    # A sum is non-finite if any entry is NaN/inf, or if finite entries are absurdly large.
    return math.isfinite(float(np.add.reduce(array, axis=None)))  # np.sum, minus its wrappers


def check_forecast(forecast: HumanForecast, *, step: int, forecaster: str) -> None:
    """Raise if a forecast slot holds NaN, inf or an overflowing value.

    Args:
        forecast: The forecast of every human slot.
        step: Control steps since the episode began (0 at reset).
        forecaster: Name for the message.

    Raises:
        SimulationError: Naming the first bad human, the step and the forecaster.
    """
    if _finite(forecast.mean) and _finite(forecast.sigma) and _finite(forecast.rho):
        return
    with np.errstate(over="ignore", invalid="ignore"):
        per_human = (
            np.abs(forecast.mean).max(axis=(0, 2))
            + np.abs(forecast.sigma).max(axis=(0, 2))
            + np.abs(forecast.rho).max(axis=0)
        )
    bad = np.flatnonzero(~(per_human < 1e30))
    who = f"human {int(bad[0])}" if len(bad) else "a human"
    raise SimulationError(
        f"step {step}: forecaster {forecaster!r} returned a non-finite forecast (NaN, inf or "
        f"overflow) for {who}; such a value is never put in an observation"
    )


def check_observation(observation: Mapping[str, np.ndarray], *, step: int, agent: str) -> None:
    """Raise if an observation holds NaN or inf.

    Raises:
        SimulationError: Naming the agent, the key and entry, the human slot where the key is
            per human, and the step.
    """
    # The observation types hand out views of one buffer: a single sum checks all their keys.
    first, shared = None, True
    for array in observation.values():
        owner = array if array.base is None else array.base
        if first is None:
            first = owner
        elif owner is not first:
            shared = False
            break
    if shared:
        if first is None or _finite(first):
            return
    elif all(_finite(a if a.base is None else a.base) for a in observation.values()):
        return
    for key, array in observation.items():
        if _finite(array):
            continue
        index = int(np.flatnonzero(~np.isfinite(array))[0]) if not np.isfinite(array).all() else 0
        slot = ""
        if key in ("humans", "forecasts", "human_mask", "forecast_mask"):
            per_slot = array.size // max(len(observation["human_mask"]), 1)
            slot = f" (human slot {index // per_slot}, nearest first)"
        raise SimulationError(
            f"step {step}: observation of {agent}: {key}[{index}] is not finite{slot}"
        )
