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
        # Every frame is written twice, at slot k and k + capacity, so that the newest n frames
        # are always one contiguous slice and last(n) is a single copy.
        self._positions = np.zeros((2 * capacity, num_agents, 2))
        self._present = np.zeros((2 * capacity, num_agents), dtype=bool)
        self._count = 0  # frames appended since the last clear
        self._make_pair_views()

    def _make_pair_views(self) -> None:
        # the same memory with both copies of a slot on one axis, so one write fills both
        capacity, agents = self.capacity, self.num_agents
        self._position_pairs = self._positions.reshape(2, capacity, agents, 2)
        self._complex_pairs = self._positions.view(np.complex128).reshape(2, capacity, agents)
        self._present_pairs = self._present.reshape(2, capacity, agents)

    def __getstate__(self) -> dict[str, object]:
        # copies and pickles keep the buffers only: views would come back as separate arrays
        return {k: v for k, v in self.__dict__.items() if not k.endswith("_pairs")}

    def __setstate__(self, state: dict[str, object]) -> None:
        self.__dict__.update(state)
        self._make_pair_views()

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
        slot = self._count % self.capacity
        self._position_pairs[:, slot] = positions
        self._present_pairs[:, slot] = present
        self._count += 1

    def append_complex(self, positions: np.ndarray, present: np.ndarray) -> None:
        """:meth:`append` of ``positions`` as complex ``x + 1j y`` ``[agents]`` m."""
        slot = self._count % self.capacity
        self._complex_pairs[:, slot] = positions
        self._present_pairs[:, slot] = present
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
        if count >= frames:
            end = (count - 1) % self.capacity + 1 + self.capacity  # one past the newest copy
            return self._positions[end - frames : end].copy(), self._present[
                end - frames : end
            ].copy()
        positions = np.zeros((frames, self.num_agents, 2))
        present = np.zeros((frames, self.num_agents), dtype=bool)
        if count:
            positions[frames - count :] = self._positions[:count]
            present[frames - count :] = self._present[:count]
        return positions, present
