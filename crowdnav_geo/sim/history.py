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
        self._positions = np.zeros((capacity, num_agents, 2))
        self._present = np.zeros((capacity, num_agents), dtype=bool)
        self._count = 0  # frames appended since the last clear

    def clear(self) -> None:
        """Forget every frame."""
        self._count = 0
        self._present[:] = False

    def __len__(self) -> int:
        return min(self._count, self.capacity)

    def append(self, positions: np.ndarray, present: np.ndarray) -> None:
        """Add one frame: ``positions [agents, 2]`` m and ``present bool [agents]``."""
        slot = self._count % self.capacity
        self._positions[slot] = positions
        self._present[slot] = present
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
        ages = np.arange(frames - 1, -1, -1)  # frames-1 .. 0 frames ago
        index = self._count - 1 - ages
        valid = index >= 0
        slots = np.where(valid, index, 0) % self.capacity
        positions = self._positions[slots]
        present = self._present[slots] & valid[:, None]
        positions[~valid] = 0.0
        return positions, present
