"""ETH/UCY data: reading, leave-one-out splits, padded windows, download and checksums."""

from crowdnav_geo.data.reader import Trajectories, read_trajectories
from crowdnav_geo.data.recordings import (
    DATA_ENV_VAR,
    FRAME_ID_PERIOD_S,
    FRAME_PERIOD_S,
    RECORDINGS,
    SCENES,
    default_cache_root,
    default_data_root,
    recording_path,
    split_recordings,
)
from crowdnav_geo.data.windows import (
    OBS_LEN,
    PRED_LEN,
    WindowSet,
    build_windows,
    concatenate_windows,
    load_windows,
)

__all__ = [
    "DATA_ENV_VAR",
    "FRAME_ID_PERIOD_S",
    "FRAME_PERIOD_S",
    "OBS_LEN",
    "PRED_LEN",
    "RECORDINGS",
    "SCENES",
    "Trajectories",
    "WindowSet",
    "build_windows",
    "concatenate_windows",
    "default_cache_root",
    "default_data_root",
    "load_windows",
    "read_trajectories",
    "recording_path",
    "split_recordings",
]
