"""``python -m filvtk`` is the ``filvtk`` command."""

from .cli import entry

entry()
