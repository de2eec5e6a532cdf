"""The hard-case stability suite, and the largest stable dt against N with the thesis's Table 2.4.

Thin wrapper around :mod:`filvtk.bench.stability` (the same as ``filvtk bench stability``):
curvature through zero, extinction, dt_max per scheme and N (explicit x-y-z RK4, k1-k2-w-L
with every IMEX scheme, Frenet k-tau-L; Table 2.4 drawn beside), the clover rod to t = 50, the
vortex pair's collapse, a rough user curve, N = 4096 -- each with a verdict and a picture.

    python benchmarks/stability.py [--quick] [--out DIR] [--case NAME ...]

Writes DIR/stability.json (keys dt_max, speed, thesis_table_2_4 as before, plus cases and
verdicts), DIR/stability.png (dt_max against N, Table 2.4) and DIR/stability_CASE.png.
Runtime: about 15 minutes (--quick: about a minute).  Exit code 1 when a verdict fails.
"""

import sys

from filvtk.bench.stability import main

if __name__ == "__main__":
    sys.exit(main())
