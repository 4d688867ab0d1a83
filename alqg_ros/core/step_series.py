"""
One series of fixed-width float64 samples keyed by step index, in a chunk-grown array.

The graph monitor receives one small sample per step and series; keeping each as its own
ndarray in a dict costs a few hundred bytes per sample (450 MB for a 60 s run). A
:class:`StepSeries` keeps the samples of steps ``0 .. capacity-1`` in one ``(capacity, width)``
float64 array with a presence mask, grown by whole chunks (at least doubling), so memory is the
data's size times a small constant. Steps that would more than double the buffer (a forged
stamp far ahead, a negative step) go to a small dict instead, so a single hostile sample cannot
make the buffer huge; they move into the buffer once it grows to reach them.
"""

from typing import Dict, Optional, Tuple

from alqg_ros.core.errors import ShapeError
import numpy as np


#: Steps added to a buffer at a time, at least (the buffer at least doubles when it grows).
CHUNK_STEPS = 4096


class StepSeries:
    """
    Samples of one series, at most one per step ``k`` (a later one replaces an earlier one).

    Parameters
    ----------
    width : int
        Number of values of a sample.
    chunk : int
        Smallest growth of the buffer, in steps.

    """

    def __init__(self, width: int, chunk: int = CHUNK_STEPS) -> None:
        """Create an empty series."""
        if int(width) < 1 or int(chunk) < 1:
            raise ShapeError(f'width and chunk must be positive, got {width} and {chunk}')
        self.width = int(width)
        self._chunk = int(chunk)
        self._values = np.empty((0, self.width), dtype=np.float64)
        self._have = np.zeros(0, dtype=bool)
        self._count = 0
        self._sparse: Dict[int, np.ndarray] = {}

    def __len__(self) -> int:
        """Return the number of steps held."""
        return self._count + len(self._sparse)

    def __contains__(self, k: object) -> bool:
        """Return whether step ``k`` is held."""
        if not isinstance(k, (int, np.integer)):
            return False
        k = int(k)
        if 0 <= k < self._have.size:
            return bool(self._have[k])
        return k in self._sparse

    def __getitem__(self, k: int) -> np.ndarray:
        """Return a copy of the sample of step ``k`` (KeyError if it is not held)."""
        k = int(k)
        if 0 <= k < self._have.size and self._have[k]:
            return self._values[k].copy()
        if k in self._sparse:
            return self._sparse[k].copy()
        raise KeyError(k)

    def __setitem__(self, k: int, value: np.ndarray) -> None:
        """Store the sample of step ``k``."""
        k = int(k)
        row = np.asarray(value, dtype=np.float64)
        if row.shape != (self.width,):
            raise ShapeError(f'a sample must have shape ({self.width},), got {row.shape}')
        if k >= self._have.size and 0 <= k < 2 * self._have.size + self._chunk:
            self._grow(k + 1)
        if 0 <= k < self._have.size:
            self._values[k] = row
            if not self._have[k]:
                self._have[k] = True
                self._count += 1
        else:
            self._sparse[k] = row.copy()

    def _grow(self, steps: int) -> None:
        """Grow the buffer to hold at least ``steps`` steps (by a chunk, at least doubling)."""
        capacity = max(steps, self._have.size + self._chunk, 2 * self._have.size)
        values = np.empty((capacity, self.width), dtype=np.float64)
        values[:self._have.size] = self._values
        have = np.zeros(capacity, dtype=bool)
        have[:self._have.size] = self._have
        self._values, self._have = values, have
        for k in [k for k in self._sparse if 0 <= k < capacity]:
            row = self._sparse.pop(k)
            self._values[k] = row
            if not self._have[k]:
                self._have[k] = True
                self._count += 1

    def first_step(self) -> Optional[int]:
        """
        Return the smallest step held.

        Returns
        -------
        int or None
            The step (None for an empty series).

        """
        candidates = list(self._sparse)
        if self._count:
            candidates.append(int(np.argmax(self._have)))
        return min(candidates) if candidates else None

    def leading(self, n_steps: int) -> int:
        """
        Return how many leading steps ``0, 1, ...`` (up to ``n_steps``) are held.

        Parameters
        ----------
        n_steps : int
            Largest count asked for.

        Returns
        -------
        int
            The count.

        """
        n_steps = max(int(n_steps), 0)
        have = self._have[:n_steps]
        absent = np.flatnonzero(~have)
        if absent.size:
            return int(absent[0])
        count = int(have.size)
        while count < n_steps and count in self._sparse:
            count += 1
        return count

    def dense(self, n_steps: int) -> Tuple[np.ndarray, np.ndarray]:
        """
        Return the samples of steps ``0 .. n_steps-1`` and which of them are held.

        Parameters
        ----------
        n_steps : int
            Number of steps.

        Returns
        -------
        values : numpy.ndarray, shape (n_steps, width)
            A copy; rows of steps not held are zero.
        have : numpy.ndarray of bool, shape (n_steps,)
            Whether each step is held.

        """
        n_steps = max(int(n_steps), 0)
        values = np.zeros((n_steps, self.width), dtype=np.float64)
        have = np.zeros(n_steps, dtype=bool)
        inside = min(n_steps, self._have.size)
        values[:inside] = self._values[:inside]
        have[:inside] = self._have[:inside]
        values[~have] = 0.0
        for k, row in self._sparse.items():
            if 0 <= k < n_steps:
                values[k], have[k] = row, True
        return values, have
