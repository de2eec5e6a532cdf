"""``python -m filvtk`` is the ``filvtk`` command."""

import sys

from .cli import main

sys.exit(main())
