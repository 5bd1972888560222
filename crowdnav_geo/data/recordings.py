"""The ETH/UCY recordings, the leave-one-out splits and where the files live on disk."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Literal

from crowdnav_geo.errors import ConfigError, DatasetNotFoundError

Part = Literal["all_data", "train", "val"]
SplitPart = Literal["train", "val", "test"]

#: The eight recordings, in sorted order (the order files are read in).
RECORDINGS: tuple[str, ...] = (
    "biwi_eth",
    "biwi_hotel",
    "crowds_zara01",
    "crowds_zara02",
    "crowds_zara03",
    "students001",
    "students003",
    "uni_examples",
)

#: Test scene name -> the recordings that form its test set.
SCENES: dict[str, tuple[str, ...]] = {
    "eth": ("biwi_eth",),
    "hotel": ("biwi_hotel",),
    "univ": ("students001", "students003"),
    "zara1": ("crowds_zara01",),
    "zara2": ("crowds_zara02",),
}

PARTS: tuple[Part, ...] = ("all_data", "train", "val")
SPLIT_PARTS: tuple[SplitPart, ...] = ("train", "val", "test")

FRAME_PERIOD_S = 0.4  # [s] between annotated frames (2.5 Hz)
FRAME_ID_PERIOD_S = 0.04  # [s] per unit of frame id (ids step by 10 per annotated frame)
FRAME_ID_STEP = 10  # frame ids between annotated frames (0.4 s): every id is first + k * 10

DATA_ENV_VAR = "CROWDGEO_DATA"


def default_cache_root() -> Path:
    """The per-user cache folder that ``crowdgeo data fetch`` fills by default."""
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "crowdnav-geo" / "eth_ucy"


def default_data_root(root: str | os.PathLike[str] | None = None) -> Path:
    """Return the ETH/UCY folder: ``root`` if given, else ``$CROWDGEO_DATA``, else the user cache.

    Args:
        root: An explicit folder holding ``all_data/``, ``train/`` and ``val/``.

    Returns:
        The folder to read from (not checked for existence).
    """
    if root is not None:
        return Path(root)
    env = os.environ.get(DATA_ENV_VAR)
    if env:
        return Path(env)
    return default_cache_root()


def file_name(recording: str, part: Part) -> str:
    """The file name of ``recording`` in ``part`` (``biwi_eth_train.txt``, ``biwi_eth.txt``...)."""
    if recording not in RECORDINGS:
        raise ConfigError(f"unknown recording {recording!r}; valid: {', '.join(RECORDINGS)}")
    if part not in PARTS:
        raise ConfigError(f"unknown part {part!r}; valid: {', '.join(PARTS)}")
    return f"{recording}.txt" if part == "all_data" else f"{recording}_{part}.txt"


def recording_path(
    recording: str, part: Part = "all_data", root: str | os.PathLike[str] | None = None
) -> Path:
    """Path of one recording's file, checked to exist.

    Raises:
        DatasetNotFoundError: The file is missing; the message says how to fetch the data.
    """
    folder = default_data_root(root)
    path = folder / part / file_name(recording, part)
    if not path.is_file():
        raise DatasetNotFoundError(
            f"ETH/UCY file {path} not found. Download the dataset with `crowdgeo data fetch` "
            f"(into {default_cache_root()}), or point the loader at an existing copy with "
            f"root=... or the {DATA_ENV_VAR} environment variable."
        )
    return path


def split_recordings(scene: str, part: SplitPart) -> list[tuple[str, Part]]:
    """The (recording, part) files of one leave-one-out split, in sorted order.

    Args:
        scene: The held-out test scene (``eth``, ``hotel``, ``univ``, ``zara1``, ``zara2``).
        part: ``test`` (the scene's ``all_data`` files), or ``train``/``val`` (the ``train/`` or
            ``val/`` files of every recording not in the scene).
    """
    if scene not in SCENES:
        raise ConfigError(f"unknown scene {scene!r}; valid: {', '.join(SCENES)}")
    if part not in SPLIT_PARTS:
        raise ConfigError(f"unknown split part {part!r}; valid: {', '.join(SPLIT_PARTS)}")
    if part == "test":
        return [(name, "all_data") for name in sorted(SCENES[scene])]
    return [(name, part) for name in sorted(RECORDINGS) if name not in SCENES[scene]]
