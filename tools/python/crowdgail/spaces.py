"""Box: gymnasium.spaces.Box when Gymnasium is importable, else the few members of it that
crowdgail's environments use (shape, dtype, low, high, sample, contains, seed)."""

import numpy as np

try:
    from gymnasium.spaces import Box
except ImportError:

    class Box:
        """A box in R^shape, low <= x <= high (Gymnasium's Box, without Gymnasium)."""

        def __init__(self, low, high, shape, dtype=np.float32, seed=None):
            self.shape = tuple(shape)
            self.dtype = np.dtype(dtype)
            self.low = np.full(self.shape, low, dtype=self.dtype)
            self.high = np.full(self.shape, high, dtype=self.dtype)
            self._rng = np.random.default_rng(seed)

        def seed(self, seed=None):
            self._rng = np.random.default_rng(seed)
            return [seed]

        def sample(self):
            """Uniform in a bounded box; a standard normal where a side is unbounded."""
            bounded = np.isfinite(self.low) & np.isfinite(self.high)
            x = self._rng.standard_normal(self.shape)
            u = self._rng.uniform(np.where(bounded, self.low, 0), np.where(bounded, self.high, 1))
            return np.where(bounded, u, x).astype(self.dtype)

        def contains(self, x):
            x = np.asarray(x)
            return x.shape == self.shape and bool(np.all(x >= self.low) and np.all(x <= self.high))

        def __contains__(self, x):
            return self.contains(x)

        def __repr__(self):
            return f"Box({self.low.min()}, {self.high.max()}, {self.shape}, {self.dtype})"
