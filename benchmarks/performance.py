"""Where the time of one step goes, per model at its example's N, and the speed targets.

Thin wrapper around :mod:`filvtk.bench.performance` (the same as ``filvtk bench
performance``): steps/s of the stepper alone, a profile split (FFT, explicit terms, tension
solve, contact, reconstruction, stepper, guards), the cost of output per frame, and the
targets curvature flow >= 3000 steps/s at N = 256, vortex pair >= 500 steps/s at N = 1024,
clover full run <= 5 s.

    python benchmarks/performance.py [--quick] [--out DIR]

Writes DIR/performance.json.  Runtime: about a minute (--quick: about 20 s).
"""

import sys

from filvtk.bench.performance import main

if __name__ == "__main__":
    sys.exit(main())
