"""Benchmarks of filvtk: what accuracy costs in time, and the hard-case stability suite.

- :mod:`filvtk.bench.accuracy`: work-precision of every applicable scheme per model
  (``filvtk bench accuracy MODEL``);
- :mod:`filvtk.bench.stability`: the hard cases, each with a verdict and a picture, and the
  largest stable dt against N (``filvtk bench stability``);
- :mod:`filvtk.bench.performance`: where the time of one step goes, and the speed targets
  (``filvtk bench performance``);
- :mod:`filvtk.bench.models`: the benchmarked models, one entry each.

Nothing here runs at import time; matplotlib is imported only to draw.
"""
