"""Keep the Properties panel on the scene's values (the client side of the plugin).

The source reports, in its information property ``SceneValues`` (JSON), the scene file's value
of every property and which properties hold the user's values (:attr:`.run.SceneRun.kept`: the
overrides and the display's Tube Radius). :func:`install` watches the ServerManager: each
"filvtk Simulation" proxy, once registered, and again after each ``UpdatePipelineInformation``
(the GUI's Apply, ``UpdatePipelineInformation()`` in Python), gets the scene's values copied
into every property the user has not set. So the panel shows the physics of the scene file that
was chosen, and after choosing another scene file that one's, while the values the user changed
stay. The values copied equal the scene's, so the source does not restart for them.

Runs where ``paraview.servermanager`` exists (the GUI, pvpython, pvbatch); elsewhere (a bare
pvserver) the panel keeps its values and the source still runs the scene's own.
"""

from __future__ import annotations

import json

__all__ = ["install", "sync", "decode"]

_HOOKED: set[str] = set()          # GlobalIDs of the proxies observed
_INSTALLED: list = []              # the proxy managers observed


def decode(text: str) -> tuple[dict[str, list], set[str]]:
    """(property -> the scene's value, the properties whose user value the panel keeps: the
    overrides and the display's, :attr:`.run.SceneRun.kept`) from ``SceneValues``."""
    try:
        data = json.loads(text or "{}")
    except ValueError:
        return {}, set()
    return dict(data.get("values", {})), set(data.get("kept", data.get("overridden", [])))


def sync(proxy) -> bool:
    """Copy the scene's values into the proxy's properties the user has not set (and push
    them); True when one changed."""
    info = proxy.GetProperty("SceneValues")
    if info is None:
        return False
    proxy.UpdatePropertyInformation(info)
    values, overridden = decode(info.GetElement(0) if info.GetNumberOfElements() else "")
    changed = False
    for name, elements in values.items():
        prop = proxy.GetProperty(name)
        if prop is None or name in overridden:
            continue
        current = [prop.GetElement(i) for i in range(prop.GetNumberOfElements())]
        if current != elements:
            prop.SetNumberOfElements(len(elements))
            for i, value in enumerate(elements):
                prop.SetElement(i, value)
            changed = True
    if changed:
        proxy.UpdateVTKObjects()
    return changed


def _hook_new(manager, xml_name: str) -> None:
    from paraview import servermanager

    session = manager.GetActiveSessionProxyManager()
    if session is None:
        return
    it = servermanager.vtkSMProxyIterator()
    it.SetSessionProxyManager(session)
    it.SetModeToOneGroup()
    it.Begin("sources")
    while not it.IsAtEnd():
        proxy = it.GetProxy()
        gid = proxy.GetGlobalIDAsString()
        if proxy.GetXMLName() == xml_name and gid not in _HOOKED:
            _HOOKED.add(gid)
            proxy.AddObserver("UpdateInformationEvent", lambda obj, _event: sync(obj))
            sync(proxy)
        it.Next()


def install(xml_name: str) -> bool:
    """Watch the proxies named ``xml_name`` (once per process); False without a
    ServerManager."""
    try:
        from paraview import servermanager
    except ImportError:
        return False
    manager = servermanager.vtkSMProxyManager.GetProxyManager()
    if manager is None:
        return False
    if not any(m is manager for m in _INSTALLED):
        _INSTALLED.append(manager)
        manager.AddObserver("RegisterEvent", lambda obj, _event: _hook_new(obj, xml_name))
        _hook_new(manager, xml_name)
    return True
