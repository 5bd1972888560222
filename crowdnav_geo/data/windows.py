"""Fixed-length windows over ETH/UCY recordings, padded into arrays for the forecaster.

A window is 20 consecutive frames (8 observed + 12 predicted) among the frame ids that occur in a
file, so a gap in the ids does not break a window. A pedestrian counts in a window only if present
in all 20 frames; a window is kept if at least 2 pedestrians count. This reproduces the
Social-STGCNN reference preprocessing (``shared/spec/PAPER.md``) without per-window loops.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from crowdnav_geo.data.reader import Trajectories, read_trajectories
from crowdnav_geo.data.recordings import SplitPart, recording_path, split_recordings
from crowdnav_geo.errors import ConfigError

OBS_LEN = 8  # observed frames (3.2 s)
PRED_LEN = 12  # predicted frames (4.8 s)
MIN_PEDESTRIANS = 2


@dataclass(frozen=True)
class WindowSet:
    """Padded windows of one split (or one recording).

    Pedestrians within a window are in ascending id order; padding slots are zero.

    Attributes:
        positions: float32 [W, T, P, 2] absolute positions [m], T = obs_len + pred_len.
        displacements: float32 [W, T, P, 2] per-step p_t - p_{t-1} [m]; step 0 is 0.
        mask: bool [W, P] True where a pedestrian occupies the slot.
        ped_ids: int64 [W, P] pedestrian ids, -1 in padding.
        frame_ids: int64 [W, T] frame ids of each window.
        recording_index: int64 [W] index into ``recordings`` of the window's source file.
        recordings: Names of the source files, e.g. ``("biwi_hotel_train",)``.
        obs_len: Observed steps (8).
    """

    positions: np.ndarray
    displacements: np.ndarray
    mask: np.ndarray
    ped_ids: np.ndarray
    frame_ids: np.ndarray
    recording_index: np.ndarray
    recordings: tuple[str, ...]
    obs_len: int = OBS_LEN

    def __len__(self) -> int:
        return int(self.positions.shape[0])

    @property
    def seq_len(self) -> int:
        """Frames per window (20)."""
        return int(self.positions.shape[1])

    @property
    def pred_len(self) -> int:
        """Predicted steps (12)."""
        return self.seq_len - self.obs_len

    @property
    def max_peds(self) -> int:
        """P, the padded pedestrian axis."""
        return int(self.positions.shape[2])

    @property
    def num_peds(self) -> np.ndarray:
        """int64 [W] pedestrians per window."""
        return self.mask.sum(axis=1).astype(np.int64)

    @property
    def obs_positions(self) -> np.ndarray:
        """float32 [W, obs_len, P, 2]."""
        return self.positions[:, : self.obs_len]

    @property
    def pred_positions(self) -> np.ndarray:
        """float32 [W, pred_len, P, 2]."""
        return self.positions[:, self.obs_len :]

    @property
    def obs_displacements(self) -> np.ndarray:
        """float32 [W, obs_len, P, 2]; the first step is 0."""
        return self.displacements[:, : self.obs_len]

    @property
    def pred_displacements(self) -> np.ndarray:
        """float32 [W, pred_len, P, 2]; step k is p(obs_len + k) - p(obs_len + k - 1)."""
        return self.displacements[:, self.obs_len :]

    def subset(self, indices: np.ndarray | list[int]) -> WindowSet:
        """The windows at ``indices``, re-padded to their own largest pedestrian count."""
        idx = np.asarray(indices, dtype=np.int64)
        mask = self.mask[idx]
        width = int(mask.sum(axis=1).max()) if len(idx) else 0
        return WindowSet(
            positions=self.positions[idx, :, :width],
            displacements=self.displacements[idx, :, :width],
            mask=mask[:, :width],
            ped_ids=self.ped_ids[idx, :width],
            frame_ids=self.frame_ids[idx],
            recording_index=self.recording_index[idx],
            recordings=self.recordings,
            obs_len=self.obs_len,
        )


def build_windows(
    trajectories: Trajectories,
    obs_len: int = OBS_LEN,
    pred_len: int = PRED_LEN,
    min_pedestrians: int = MIN_PEDESTRIANS,
    name: str | None = None,
) -> WindowSet:
    """Cut one recording into windows, vectorised over windows and pedestrians.

    Args:
        trajectories: Rows of one recording.
        obs_len: Observed frames per window.
        pred_len: Predicted frames per window.
        min_pedestrians: Keep a window only if this many pedestrians span all its frames.
        name: Recording name stored in ``recordings`` (default: the file's stem).

    Returns:
        The recording's windows, stride 1, padded to its own maximum pedestrian count.
    """
    if obs_len < 2 or pred_len < 1:
        raise ConfigError(f"need obs_len >= 2 and pred_len >= 1, got {obs_len} and {pred_len}")
    seq_len = obs_len + pred_len
    frame_values, frame_index = np.unique(trajectories.frames, return_inverse=True)
    _, ped_index = np.unique(trajectories.peds, return_inverse=True)
    ped_values = np.unique(trajectories.peds)
    num_frames, num_peds = len(frame_values), len(ped_values)

    grid = np.zeros((num_frames, num_peds, 2), dtype=np.float64)
    present = np.zeros((num_frames, num_peds), dtype=bool)
    grid[frame_index, ped_index] = trajectories.xy
    present[frame_index, ped_index] = True

    num_starts = max(num_frames - seq_len + 1, 0)
    counts = np.concatenate([np.zeros((1, num_peds), np.int64), np.cumsum(present, axis=0)])
    full = (counts[seq_len : seq_len + num_starts] - counts[:num_starts]) == seq_len  # [S, Q]
    kept_starts = np.flatnonzero(full.sum(axis=1) >= min_pedestrians)
    full = full[kept_starts]
    width = int(full.sum(axis=1).max()) if len(kept_starts) else 0

    window_of, ped_of = np.nonzero(full)  # row-major: by window, then ascending pedestrian id
    slot_of = np.cumsum(full, axis=1)[window_of, ped_of] - 1
    steps = kept_starts[window_of][:, None] + np.arange(seq_len)[None, :]  # [K, T]
    tracks = grid[steps, ped_of[:, None]]  # [K, T, 2]
    moves = np.zeros_like(tracks)
    moves[:, 1:] = tracks[:, 1:] - tracks[:, :-1]

    num_windows = len(kept_starts)
    positions = np.zeros((num_windows, seq_len, width, 2), dtype=np.float32)
    displacements = np.zeros_like(positions)
    mask = np.zeros((num_windows, width), dtype=bool)
    ped_ids = np.full((num_windows, width), -1, dtype=np.int64)
    positions[window_of, :, slot_of] = tracks
    displacements[window_of, :, slot_of] = moves
    mask[window_of, slot_of] = True
    ped_ids[window_of, slot_of] = ped_values[ped_of]
    frame_ids = frame_values[kept_starts[:, None] + np.arange(seq_len)[None, :]]
    return WindowSet(
        positions=positions,
        displacements=displacements,
        mask=mask,
        ped_ids=ped_ids,
        frame_ids=frame_ids.astype(np.int64).reshape(num_windows, seq_len),
        recording_index=np.zeros(num_windows, dtype=np.int64),
        recordings=(name or trajectories.path.stem,),
        obs_len=obs_len,
    )


def concatenate_windows(sets: list[WindowSet]) -> WindowSet:
    """Stack window sets, padding every set to the widest pedestrian axis."""
    if not sets:
        raise ConfigError("concatenate_windows needs at least one WindowSet")
    width = max(ws.max_peds for ws in sets)
    seq_len = sets[0].seq_len

    def pad(array: np.ndarray, axis: int, fill: float | int | bool) -> np.ndarray:
        extra = width - array.shape[axis]
        if extra == 0:
            return array
        pad_width = [(0, 0)] * array.ndim
        pad_width[axis] = (0, extra)
        return np.pad(array, pad_width, constant_values=fill)

    recordings: list[str] = []
    offsets = []
    for ws in sets:
        offsets.append(len(recordings))
        recordings.extend(ws.recordings)
    return WindowSet(
        positions=np.concatenate([pad(ws.positions, 2, 0.0) for ws in sets]),
        displacements=np.concatenate([pad(ws.displacements, 2, 0.0) for ws in sets]),
        mask=np.concatenate([pad(ws.mask, 1, False) for ws in sets]),
        ped_ids=np.concatenate([pad(ws.ped_ids, 1, -1) for ws in sets]),
        frame_ids=np.concatenate([ws.frame_ids.reshape(-1, seq_len) for ws in sets]),
        recording_index=np.concatenate(
            [ws.recording_index + off for ws, off in zip(sets, offsets, strict=True)]
        ),
        recordings=tuple(recordings),
        obs_len=sets[0].obs_len,
    )


def load_windows(
    scene: str,
    part: SplitPart,
    root: str | os.PathLike[str] | None = None,
    obs_len: int = OBS_LEN,
    pred_len: int = PRED_LEN,
) -> WindowSet:
    """Windows of one leave-one-out split part (e.g. ``load_windows("eth", "train")``).

    Args:
        scene: Held-out test scene: ``eth``, ``hotel``, ``univ``, ``zara1`` or ``zara2``.
        part: ``train``, ``val`` or ``test``.
        root: ETH/UCY folder (default: ``$CROWDGEO_DATA``, else the user cache).
        obs_len: Observed frames per window.
        pred_len: Predicted frames per window.
    """
    sets = []
    for recording, file_part in split_recordings(scene, part):
        path = recording_path(recording, file_part, root)
        sets.append(build_windows(read_trajectories(path), obs_len, pred_len, name=path.stem))
    return concatenate_windows(sets)
