"""What accuracy costs in time: work-precision diagrams of every applicable scheme, per model.

Thin wrapper around :mod:`filvtk.bench.accuracy` (the same as ``filvtk bench accuracy``):
curvature flow on the thesis curve (L and shape at t* = 0.75; SBDF1-4, CNAB2, MCNAB2, CNLF in
k1-k2-w-L, SBDF4/SBDF2 in k-tau-L, explicit RK4 in x-y-z), the vortex pair (collapse time),
the clover rod (writhe) when its example exists.

    python benchmarks/accuracy.py MODEL [--quick] [--out DIR]     (MODEL or all)

Writes DIR/accuracy_MODEL.json and DIR/accuracy_MODEL.png.  Runtime: a few minutes per model
(--quick: about a minute).
"""

import sys

from filvtk.bench.accuracy import main

if __name__ == "__main__":
    sys.exit(main())
