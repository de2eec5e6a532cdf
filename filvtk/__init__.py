"""filvtk: stiffness-free simulation of 3-D filaments with VTK output.

The curated public API (interface section 4)::

    scene = filvtk.load_scene("examples/clover.toml", overrides={"time.end": 4.0})
    for frame in filvtk.Simulation(scene).frames():
        mesh = frame.to_pyvista(tube=True)
    filvtk.run(scene, out="out/clover")
    filvtk.sweep("examples/sweeps/michell.toml", out="out/michell")   # many runs, on Dask

Own physics plugs in with ``filvtk.register_effect`` / ``filvtk.register_model``
(docs/extending.md); progress, frame and end callbacks and a stop request: :mod:`filvtk.events`.
Names are imported lazily so that the numerical core stays importable without VTK.
"""

__version__ = "0.1.0"

_API = {
    "load_scene": ("filvtk.scene", "load_scene"),
    "Scene": ("filvtk.scene", "Scene"),
    "Simulation": ("filvtk.simulation", "Simulation"),
    "run": ("filvtk.simulation", "run"),
    "sweep": ("filvtk.sweeps", "sweep"),
    "validate": ("filvtk.simulation", "validate"),
    "register_effect": ("filvtk.parts", "register_effect"),
    "register_model": ("filvtk.parts", "register_model"),
    "Frame": ("filvtk.frame", "Frame"),
    "Callback": ("filvtk.events", "Callback"),
    "Progress": ("filvtk.events", "Progress"),
    "StopRequest": ("filvtk.events", "StopRequest"),
    "SceneError": ("filvtk.errors", "SceneError"),
    "UnstableRun": ("filvtk.errors", "UnstableRun"),
    "OutputError": ("filvtk.errors", "OutputError"),
}

__all__ = [*_API, "__version__"]


#: modules the API's documentation names as ``filvtk.MODULE.name`` (docs/interface.md)
_MODULES = ("scene",)


def __getattr__(name):
    if name in _API:
        import importlib

        module, attr = _API[name]
        return getattr(importlib.import_module(module), attr)
    if name in _MODULES:
        import importlib

        return importlib.import_module(f"filvtk.{name}")
    raise AttributeError(f"module 'filvtk' has no attribute {name!r}")


def __dir__():
    """The public names too (they are attributes only once used): for tab completion."""
    return sorted({*globals(), *__all__})
