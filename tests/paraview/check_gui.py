"""The ParaView GUI (``paraview --script``), plugin auto-loaded from PV_PLUGIN_PATH.

Creates the source as the Sources menu does (no scene file), then chooses the scene file and
End Time and updates its information as Apply does; shows it in the render view, moves the
animation to ``FILVTK_GUI_TIME`` as the toolbar does, renders, and writes to
``FILVTK_GUI_OUT`` (JSON) what the view's pipeline got, the property values the panel shows
and the plugins loaded from PV_PLUGIN_PATH; then quits (``paraview --script`` would
otherwise keep the window open).
"""

import json
import os

from paraview import simple
from paraview.modules.vtkRemotingCore import vtkPVPluginTracker

result = {"defined": hasattr(simple, "filvtkSimulation")}
try:
    tracker = vtkPVPluginTracker.GetInstance()
    folder = os.path.realpath(os.environ["PV_PLUGIN_PATH"])
    result["plugins"] = sorted(
        os.path.basename(tracker.GetPluginFileName(i)) for i in range(tracker.GetNumberOfPlugins())
        if tracker.GetPluginLoaded(i)
        and os.path.realpath(tracker.GetPluginFileName(i)).startswith(folder))
    src = simple.filvtkSimulation()
    src.SceneFile = os.environ["FILVTK_GUI_SCENE"]
    src.EndTime = float(os.environ["FILVTK_GUI_END"])
    src.UpdatePipelineInformation()
    result.update(panel_dt=src.TimeStep, panel_every=src.OutputInterval,
                  panel_end=src.EndTime, tube=src.Tube, model=src.Model)
    view = simple.GetActiveViewOrCreate("RenderView")
    simple.Show(src, view)
    animation = simple.GetAnimationScene()
    animation.UpdateAnimationUsingDataTimeSteps()
    animation.AnimationTime = float(os.environ["FILVTK_GUI_TIME"])
    simple.Render(view)
    data = simple.servermanager.Fetch(src)
    result.update(view_time=view.ViewTime, points=data.GetNumberOfPoints(),
                  strips=data.GetNumberOfStrips(),
                  time=data.GetFieldData().GetArray("TimeValue").GetValue(0),
                  animation_times=list(simple.GetTimeKeeper().TimestepValues))
finally:
    with open(os.environ["FILVTK_GUI_OUT"], "w") as fh:
        json.dump(result, fh)
    os._exit(0)
