"""Which ETH/UCY windows a forecaster trains, validates and is tested on."""

from __future__ import annotations

import os

from crowdnav_geo.data import (
    RECORDINGS,
    SCENES,
    WindowSet,
    build_windows,
    concatenate_windows,
    load_windows,
    read_trajectories,
    recording_path,
)
from crowdnav_geo.data.simulated import is_sim_source, simulated_windows
from crowdnav_geo.errors import ConfigError

#: Pseudo-scene of the deploy checkpoint: the train/ and val/ files of all eight recordings.
ALL_SCENES = "all"


def split_windows(scene: str, part: str, root: str | os.PathLike[str] | None = None) -> WindowSet:
    """Windows of a leave-one-out split part, or of every recording for ``scene="all"``.

    Args:
        scene: ``eth``, ``hotel``, ``univ``, ``zara1``, ``zara2``, ``all``, or a simulated
            source ``sim:<scenarios>:<behavior>:<first>-<last>``
            (:mod:`crowdnav_geo.data.simulated`; parts ``train`` and ``val``).
        part: ``train``, ``val`` or ``test`` (``all`` has no test part).
        root: ETH/UCY folder (default: ``$CROWDGEO_DATA``).
    """
    if is_sim_source(scene):
        return simulated_windows(scene, part)
    if scene != ALL_SCENES:
        if scene not in SCENES:
            raise ConfigError(f"unknown scene {scene!r}; valid: {', '.join(SCENES)}, {ALL_SCENES}")
        return load_windows(scene, part, root)  # type: ignore[arg-type]
    if part not in ("train", "val"):
        raise ConfigError(f"scene 'all' has parts 'train' and 'val', not {part!r}")
    sets = []
    for recording in RECORDINGS:
        path = recording_path(recording, part, root)  # type: ignore[arg-type]
        sets.append(build_windows(read_trajectories(path), name=path.stem))
    return concatenate_windows(sets)
