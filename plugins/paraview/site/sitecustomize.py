"""Make Python plugins loadable in Debian's ParaView 5.11 (put this folder on PYTHONPATH).

It lives in ``plugins/paraview/site/``, not beside the plugin: ParaView would load it as a
second plugin from ``PV_PLUGIN_PATH``.

That build's ``paraview.detail.pythonalgorithm`` does ``from inspect import getargspec``,
which Python 3.11 removed: every Python plugin then fails with ``ImportError: cannot import
name 'getargspec' from 'inspect'``.  The fix must run before ParaView imports that module,
i.e. before any plugin loads, so it lives here, where Python runs it at start-up::

    PYTHONPATH=/path/to/filvtk/plugins/paraview/site paraview

The ``sitecustomize`` this one shadows on ``sys.path`` (Debian has one) is then run too.
"""

import importlib.util
import inspect
import os
import sys

if not hasattr(inspect, "getargspec"):
    inspect.getargspec = inspect.getfullargspec      # same fields first: args, varargs, ...


def _run_shadowed() -> None:
    """Run the next ``sitecustomize.py`` on sys.path after this one (once per process)."""
    if getattr(sys, "_filvtk_sitecustomize_done", False):
        return
    sys._filvtk_sitecustomize_done = True
    here = os.path.dirname(os.path.abspath(__file__))
    for entry in sys.path:
        folder = os.path.abspath(entry or os.getcwd())
        path = os.path.join(folder, "sitecustomize.py")
        if folder != here and os.path.isfile(path):
            spec = importlib.util.spec_from_file_location("_shadowed_sitecustomize", path)
            spec.loader.exec_module(importlib.util.module_from_spec(spec))
            return


_run_shadowed()
