"""A fixed-size ring buffer of agent positions sampled at the forecaster's frame period."""

from __future__ import annotations

import numpy as np


class HistoryBuffer:
    """The last ``capacity`` frames of ``num_agents`` positions plus who was present.

    Appending overwrites the oldest frame in place, so memory stays constant however long the
    simulation runs; :meth:`last` copies only the frames asked for.

    Args:
        capacity: Frames kept.
        num_agents: Agents per frame (fixed for the buffer's life).
    """

    def __init__(self, capacity: int, num_agents: int) -> None:
        if capacity < 1:
            raise ValueError(f"history capacity must be >= 1, got {capacity}")
        self.capacity = capacity
        self.num_agents = num_agents
        # Every frame is written twice, at slot k of both halves of axis 0, so that the newest n
        # frames are always one contiguous slice of the flattened halves and last(n) is a single
        # copy; one write fills both copies. Positions are complex x + 1j y, as the simulation
        # holds them.
        self._positions = np.zeros((2, capacity, num_agents), dtype=np.complex128)
        self._present = np.zeros((2, capacity, num_agents), dtype=bool)
        self._count = 0  # frames appended since the last clear

    def clear(self) -> None:
        """Forget every frame."""
        self._count = 0
        self._present[:] = False

    def __len__(self) -> int:
        return min(self._count, self.capacity)

    @property
    def frames_appended(self) -> int:
        """Frames appended since the last clear (not capped at the capacity)."""
        return self._count

    def append(self, positions: np.ndarray, present: np.ndarray) -> None:
        """Add one frame: ``positions [agents, 2]`` m and ``present bool [agents]``."""
        xy = np.ascontiguousarray(positions, dtype=np.float64).reshape(self.num_agents, 2)
        self.append_complex(xy.view(np.complex128).reshape(self.num_agents), present)

    def append_complex(self, positions: np.ndarray, present: np.ndarray) -> None:
        """:meth:`append` of ``positions`` as complex ``x + 1j y`` ``[agents]`` m."""
        slot = self._count % self.capacity
        self._positions[:, slot] = positions
        self._present[:, slot] = present
        self._count += 1

    def last(self, frames: int) -> tuple[np.ndarray, np.ndarray]:
        """The newest ``frames`` frames, oldest first.

        Frames from before the first append are zero positions with ``present`` False.

        Args:
            frames: How many frames, ``1 <= frames <= capacity``.

        Returns:
            ``(positions [frames, agents, 2] m, present bool [frames, agents])``; last = now.
        """
        if not 1 <= frames <= self.capacity:
            raise ValueError(f"frames must be in [1, {self.capacity}], got {frames}")
        count = self._count
        rows = 2 * self.capacity, self.num_agents
        positions, present = self._positions.reshape(rows), self._present.reshape(rows)
        if count >= frames:
            end = (count - 1) % self.capacity + 1 + self.capacity  # one past the newest copy
            newest = positions[end - frames : end].copy()
            return _xy(newest), present[end - frames : end].copy()
        padded = np.zeros((frames, self.num_agents), dtype=np.complex128)
        seen = np.zeros((frames, self.num_agents), dtype=bool)
        if count:
            padded[frames - count :] = positions[:count]
            seen[frames - count :] = present[:count]
        return _xy(padded), seen


def _xy(frames: np.ndarray) -> np.ndarray:
    """Positions complex ``[T, agents]`` -> float ``[T, agents, 2]`` (a view of the same array)."""
    return frames.view(np.float64).reshape(*frames.shape, 2)
