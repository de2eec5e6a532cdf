"""The time stepper's own cost per step, per IMEX scheme, on a problem that costs nothing.

A multistep step is one matmul of a coefficient row with the history, one division per mode
and the problem's two calls; at N = 270 it should cost well under 20 us (the explicit terms of
every model cost more).  Prints JSON: microseconds per step (the fastest of 5 batches of 2000
steps) per scheme.  Runtime: a few seconds.

    python benchmarks/stepper.py
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from filvtk.timesteppers import SCHEMES, IMEXScheme, Stepper  # noqa: E402

N, STEPS, BATCHES = 270, 2000, 5


class Cheap:
    """The problem's own cost is ~0.1 us per call."""

    def __init__(self, n):
        self.f, self.sigma = np.zeros(n, complex), 1j * np.arange(n, dtype=float)

    def explicit(self, t, u):
        return self.f

    def symbol(self, t, u):
        return self.sigma


def overhead(name: str) -> float:
    """Microseconds per step of ``name`` (fastest batch)."""
    st = Stepper(name, Cheap(N), 1e-7, 0.0, np.ones(N))
    for _ in range(10):
        st.step()
    best = float("inf")
    for _ in range(BATCHES):
        start = time.perf_counter()
        for _ in range(STEPS):
            st.step()
        best = min(best, (time.perf_counter() - start) / STEPS)
    return best * 1e6


if __name__ == "__main__":
    names = [n for n, s in SCHEMES.items() if isinstance(s, IMEXScheme)]
    result = {"N": N, "us_per_step": {n: round(overhead(n), 2) for n in names}, "target_us": 20}
    print(json.dumps(result, indent=2))
