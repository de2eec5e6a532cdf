"""The ParaView GUI (``paraview --script``), plugin auto-loaded from PV_PLUGIN_PATH.

Shows the source in the render view, moves the animation to ``FILVTK_GUI_TIME`` as the toolbar
does, renders, and writes what the view's pipeline got to ``FILVTK_GUI_OUT`` (JSON); then quits
(``paraview --script`` would otherwise keep the window open).
"""

import json
import os

from paraview import simple

result = {"defined": hasattr(simple, "filvtkSimulation")}
try:
    src = simple.filvtkSimulation(SceneFile=os.environ["FILVTK_GUI_SCENE"],
                                  EndTime=float(os.environ["FILVTK_GUI_END"]), Tube=1)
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
