"""ParaView plugin: the source "filvtk Simulation" runs a filvtk scene inside the pipeline.

Load it with Tools > Manage Plugins > Load New (this file), or put this folder on
``PV_PLUGIN_PATH`` (it is the folder's only plugin: the helpers are the package
``filvtk_paraview/`` beside it); from Python: ``LoadPlugin(path, ns=globals())``.  Debian's
ParaView 5.11 needs ``inspect.getargspec`` restored before the plugin loads: put ``site/`` of
this folder on ``PYTHONPATH`` (its ``sitecustomize.py`` does it), see docs/paraview.md.

The source is time-aware: it reports the scene's output times (``TimestepValues``), computes
frames on demand, keeps every computed frame, continues from the last state when asked for a
later time and answers earlier times from that cache.  Its properties are generated from the
registered models and effects (:mod:`filvtk_paraview.properties`) and show the scene file's
values; a changed value overrides the scene's key (:mod:`filvtk_paraview.run` has the rules:
a change restarts the run, a longer End Time continues it).  Output port 0 is the filaments
(``vtkPolyData``, interface section 3), port 1 the diagnostics time series up to the shown
time (``vtkTable``).

filvtk is taken from the repository checkout this file sits in (``plugins/paraview/``), else
from ParaView's Python path.  A bad scene or value gives an error message and an empty output;
an unstable run shows its last good frame with an error saying why; nothing raises out of the
pipeline.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import sys
import traceback
from pathlib import Path
from xml.sax.saxutils import escape

import numpy as np
from paraview.util.vtkAlgorithm import VTKPythonAlgorithmBase, smhint, smproperty, smproxy
from vtkmodules.vtkCommonCore import vtkOutputWindow
from vtkmodules.vtkCommonDataModel import vtkDataObject, vtkPolyData, vtkTable

HERE = Path(__file__).resolve().parent
CHECKOUT = HERE.parents[1]          # plugins/paraview/ -> the repository folder
LABEL = "filvtk Simulation"
ERROR, WARNING = "DisplayErrorText", "DisplayWarningText"   # vtkOutputWindow's levels


# --------------------------------------------------------------------------- finding filvtk
def _load(name: str, init: Path, package: bool = False):
    """Import the module (or package) at ``init`` under ``name``, without touching sys.path."""
    if name in sys.modules:
        return sys.modules[name]
    spec = importlib.util.spec_from_file_location(
        name, init, submodule_search_locations=[str(init.parent)] if package else None)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except BaseException:
        del sys.modules[name]
        raise
    return module


def _howto(problem: str) -> str:
    return (f"{LABEL}: {problem}. The plugin looks for the filvtk package in {CHECKOUT} (the "
            "checkout, when this file is its plugins/paraview/filvtk_plugin.py), then on "
            "ParaView's Python path. Fix: keep this file in plugins/paraview/ of a filvtk "
            "checkout, or start ParaView with the folder that contains filvtk/ on the path: "
            "PYTHONPATH=/path/to/checkout paraview (never a pip venv: its VTK crashes ParaView). "
            "filvtk needs numpy >= 1.24 and scipy in ParaView's Python "
            "(Debian/Ubuntu: sudo apt-get install python3-numpy python3-scipy).")


class FilvtkUnavailable(RuntimeError):
    """filvtk cannot run in this ParaView (not an ImportError: ParaView 5.11 would then load
    the plugin a second time, with the deprecated ``imp`` module)."""


def _import_filvtk():
    """The filvtk package, or FilvtkUnavailable saying what to do."""
    try:
        if "filvtk" not in sys.modules and (CHECKOUT / "filvtk" / "__init__.py").is_file():
            _load("filvtk", CHECKOUT / "filvtk" / "__init__.py", package=True)
        package = importlib.import_module("filvtk")
        importlib.import_module("filvtk.scene")
    except ImportError as err:
        raise FilvtkUnavailable(_howto(f"cannot import filvtk ({err})")) from None
    if np.lib.NumpyVersion(np.__version__) < "1.24.0":
        raise FilvtkUnavailable(_howto(f"ParaView's numpy is {np.__version__}"))
    if importlib.util.find_spec("scipy") is None:
        raise FilvtkUnavailable(_howto("ParaView's Python has no scipy"))
    return package


filvtk = _import_filvtk()
_load("filvtk_paraview", HERE / "filvtk_paraview" / "__init__.py", package=True)
properties = importlib.import_module("filvtk_paraview.properties")
run = importlib.import_module("filvtk_paraview.run")
vtkdata = importlib.import_module("filvtk_paraview.vtkdata")

paraview_plugin_name = "filvtk"
paraview_plugin_version = filvtk.__version__


def _info(name: str, label: str, kind: str, doc: str, visible: bool = True) -> str:
    """An information-only property read with ``Get<name>``."""
    helper = "<SimpleStringInformationHelper/>" if kind == "String" else ""
    extra = ("" if visible else ' panel_visibility="never"') + \
        ("" if kind == "String" else ' default_values="0"')
    return (f'<{kind}VectorProperty name="{name}" label="{label}" command="Get{name}" '
            f'number_of_elements="1" information_only="1"{extra}>{helper}'
            f"<Documentation>{escape(doc)}</Documentation></{kind}VectorProperty>")


SCENE_PROPERTIES, SCENE_GROUPS = properties.properties_xml()
#: the properties, in the order of the Properties panel
PROPERTIES = "".join([
    '<StringVectorProperty name="SceneFile" label="Scene File" command="SetSceneFile" '
    'number_of_elements="1" default_values=""><FileListDomain name="files"/>'
    "<Documentation>The filvtk scene (TOML), e.g. examples/clover.toml of the repository. "
    "The properties below then show its values.</Documentation>"
    '<Hints><FileChooser extensions="toml" file_description="filvtk scene"/></Hints>'
    "</StringVectorProperty>",
    SCENE_PROPERTIES,
    '<IntVectorProperty name="Tube" label="Tube" command="SetTube" number_of_elements="1" '
    'default_values="1"><BooleanDomain name="bool"/><Documentation>Also output the tube '
    "surface around each filament (as filvtk run's tube_NNNNNN.vtp): its points and triangle "
    "strips follow the centerline's, with the point arrays interpolated. Does not restart the "
    "simulation.</Documentation></IntVectorProperty>",
    '<Property name="Restart" command="Restart" panel_widget="command_button">'
    "<Documentation>Forget every computed frame and read the scene file again (after editing "
    "it).</Documentation></Property>",
    _info("FramesComputed", "Frames Computed", "Int", "Frames computed so far, over every "
          "run; frames shown again from the cache are not counted."),
    _info("RunsStarted", "Runs Started", "Int", "How many times the simulation started "
          "computing from t = 0."),
    _info("SimulatedTime", "Simulated Time", "Double", "The time the simulation has reached "
          "(after an abort: where it stopped, at a whole number of steps; the next update "
          "continues from there)."),
    _info("SceneValues", "Scene Values", "String", "JSON: the scene file's value of every "
          "property (and its model), and the properties whose value overrides it.",
          visible=False),
    SCENE_GROUPS,
])


class _Progress:
    """The simulation's progress callback: ParaView's progress (``UpdateProgress``, the
    status bar) over the simulated time of the frames being computed, in steps of at least
    1 %."""

    STEP = 0.01

    def __init__(self, source):
        self.source = source
        self.aim(0.0, 0.0)

    def aim(self, first_time: float, target_time: float) -> None:
        """The simulated times ``first_time`` .. ``target_time`` are being computed."""
        self.first, self.target_time = first_time, target_time
        self.span = max(target_time - first_time, 1e-300)
        self.shown = 0.0

    def on_progress(self, progress) -> None:
        fraction = (progress.time - self.first) / self.span
        if self.shown + self.STEP <= fraction < 1.0:
            self.shown = fraction
            self.source.UpdateProgress(fraction)
            self.source.SetProgressText(
                f"filvtk: t = {progress.time:.4g} of {self.target_time:.4g}")


def _setters(cls):
    """``Set<name>`` (and ``Clear<name>`` for per-filament ones) of every scene property."""
    for prop in properties.scene_properties():
        def setter(self, *value, _name=prop.name):
            self._set(_name, value)

        def clear(self, _name=prop.name):
            self._run.clear_value(_name)

        def append(self, value, _name=prop.name):
            if self._run.append_value(_name, value):
                self.Modified()

        if prop.per_filament:
            setattr(cls, f"Set{prop.name}", append)
            setattr(cls, f"Clear{prop.name}", clear)
        else:
            setattr(cls, f"Set{prop.name}", setter)
    return cls


# --------------------------------------------------------------------------- the source
@smproxy.source(name="FilvtkSimulation", label=LABEL)
@smhint.xml('<ShowInMenu category="filvtk"/>')
@smproperty.xml(PROPERTIES)
@smproperty.xml('<OutputPort name="Filaments" index="0"/>'
                '<OutputPort name="Diagnostics" index="1"/>'
                '<Documentation short_help="Run a filvtk scene in the pipeline">'
                "Simulates the filaments of a filvtk scene (TOML) and outputs, at the "
                "animation time, the centerline with every point array (port 0) and the "
                "diagnostics time series (port 1, for a Line Chart view). Frames are computed "
                "on demand and cached.</Documentation>")
@_setters
class FilvtkSimulation(VTKPythonAlgorithmBase):
    """A filvtk :class:`~filvtk.simulation.Simulation` as a time-aware ParaView source."""

    def __init__(self):
        VTKPythonAlgorithmBase.__init__(self, nInputPorts=0, nOutputPorts=2)
        self._tube = True
        self._progress = _Progress(self)
        self._run = run.SceneRun([self._progress], stop=self.GetAbortExecute)

    # --- pipeline ports ------------------------------------------------------------------------
    def FillOutputPortInformation(self, port, info):
        info.Set(vtkDataObject.DATA_TYPE_NAME(), "vtkTable" if port == 1 else "vtkPolyData")
        return 1

    # --- properties ----------------------------------------------------------------------------
    def SetSceneFile(self, path):
        if self._run.set_path(str(path or "")):
            self.Modified()

    def _set(self, name: str, value) -> None:
        if self._run.set_value(name, value):
            self.Modified()

    def SetTube(self, on):
        if bool(on) != self._tube:
            self._tube = bool(on)
            self.Modified()

    def Restart(self):
        self._run.restart()
        self.Modified()

    def GetFramesComputed(self):
        return self._run.frames_computed

    def GetRunsStarted(self):
        return self._run.runs_started

    def GetSimulatedTime(self):
        return self._run.sim.time if self._run.sim is not None else 0.0

    def SetModel(self, model):
        """The scene's model, copied into the panel (for which properties it shows): no
        effect here."""

    def GetSceneValues(self):
        values = {**self._run.own, "Model": [self._run.model]} if self._run.model else {}
        return json.dumps({"values": values, "overridden": self._run.overridden,
                           "kept": self._run.kept})

    @smproperty.doublevector(name="TimestepValues", information_only="1",
                             si_class="vtkSITimeStepsProperty")
    def GetTimestepValues(self):
        return list(self._run.times)

    # --- VTK pipeline passes ---------------------------------------------------------------------
    def RequestInformation(self, request, inInfoVec, outInfoVec):
        if self._run.stale:
            try:
                self._run.refresh()
            except Exception:          # never let a bug escape into the pipeline
                self._run.problem = "could not start:\n" + traceback.format_exc()
            while self._run.notes:
                self._message(WARNING, self._run.notes.pop(0))
        executive = self.GetExecutive()
        times = self._run.times if not self._run.problem else []
        for port in range(self.GetNumberOfOutputPorts()):
            info = outInfoVec.GetInformationObject(port)
            info.Remove(executive.TIME_STEPS())
            info.Remove(executive.TIME_RANGE())
            if times:                  # at once: an Append each takes O(n^2) (4 s for 1e5)
                info.Set(executive.TIME_STEPS(), times, len(times))
                info.Set(executive.TIME_RANGE(), [times[0], times[-1]], 2)
        return 1

    def RequestData(self, request, inInfoVec, outInfoVec):
        poly_out = vtkPolyData.GetData(outInfoVec, 0)
        table_out = vtkTable.GetData(outInfoVec, 1)
        sim = self._run
        try:
            wanted = sim.index(self._update_time(request, outInfoVec)) if not sim.problem \
                else 0
            if not sim.problem:
                self._progress.aim(sim.sim.time, sim.times[wanted])
            index, note = sim.compute_to(wanted)
            if self.GetAbortExecute():   # honoured: this VTK leaves the flag set for the next
                self.SetAbortExecute(0)  # update
            if note is not None:
                self._message(ERROR if note[0] == run.ERROR else WARNING, note[1])
            frame = sim.cache[sim.steps[index]]
            poly_out.ShallowCopy(self._filaments(frame))
            table_out.ShallowCopy(vtkdata.diagnostics_table(sim.frames(index)))
        except Exception as err:       # never let anything escape into the pipeline
            poly_out.Initialize()
            table_out.Initialize()
            self._message(ERROR, str(err) if isinstance(err, run.Failed) else
                          "unexpected failure:\n" + traceback.format_exc())
            return 1
        for out in (poly_out, table_out):
            out.GetInformation().Set(vtkDataObject.DATA_TIME_STEP(), frame.time)
        return 1

    def _update_time(self, request, outInfoVec) -> float | None:
        """The time asked for on the output port that made the request (None: not given)."""
        executive = self.GetExecutive()
        port = request.Get(executive.FROM_OUTPUT_PORT()) \
            if request.Has(executive.FROM_OUTPUT_PORT()) else 0
        info = outInfoVec.GetInformationObject(max(port, 0))
        key = executive.UPDATE_TIME_STEP()
        return info.Get(key) if info.Has(key) else None

    def _filaments(self, frame) -> vtkPolyData:
        out = self._run.scene.output
        radius = self._run.value("TubeRadius", out.tube_radius)
        return vtkdata.filaments_polydata(frame, self._tube, radius, out.tube_sides)

    # --- messages ----------------------------------------------------------------------------
    def _message(self, level: str, text: str) -> None:
        """Show ``text`` in ParaView's output window (and on stderr in pvpython) at ``level``."""
        getattr(vtkOutputWindow.GetInstance(), level)(f"{LABEL}: {text}\n")


importlib.import_module("filvtk_paraview.sync").install("FilvtkSimulation")
