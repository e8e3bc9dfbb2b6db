"""Running mean / standard deviation of the actor and critic inputs (OpenAI baselines / HGG style)."""

from __future__ import annotations

import numpy as np


class RunningNormalizer:
    """Per-dimension running statistics; `normalize` gives clip((x - mean) / std, -clip, clip).

    Sums are kept in float64 so that long runs do not drift; std is at least `eps`. Before the
    first update mean is 0 and std 1.
    """

    def __init__(self, size: int, eps: float = 1e-2, clip: float = 5.0):
        self.size, self.eps, self.clip = size, eps, clip
        self.sum = np.zeros(size)
        self.sumsq = np.zeros(size)
        self.count = 0
        self._refresh()

    def _refresh(self) -> None:
        if self.count == 0:
            self.mean, self.std = np.zeros(self.size, np.float32), np.ones(self.size, np.float32)
            return
        mean = self.sum / self.count
        var = np.maximum(self.eps**2, self.sumsq / self.count - np.square(mean))
        self.mean, self.std = mean.astype(np.float32), np.sqrt(var).astype(np.float32)

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64).reshape(-1, self.size)
        self.sum += x.sum(0)
        self.sumsq += np.square(x).sum(0)
        self.count += x.shape[0]
        self._refresh()

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip((np.asarray(x, dtype=np.float32) - self.mean) / self.std, -self.clip, self.clip)

    def state_dict(self) -> dict:
        return {"sum": self.sum.copy(), "sumsq": self.sumsq.copy(), "count": self.count, "eps": self.eps, "clip": self.clip}

    def load_state_dict(self, state: dict) -> None:
        self.sum = np.asarray(state["sum"], dtype=np.float64).reshape(self.size).copy()
        self.sumsq = np.asarray(state["sumsq"], dtype=np.float64).reshape(self.size).copy()
        self.count, self.eps, self.clip = int(state["count"]), float(state["eps"]), float(state["clip"])
        self._refresh()
