"""The helpers of the ParaView plugin ``plugins/paraview/filvtk_plugin.py`` (not plugins).

- :mod:`.properties`: the source's scene properties, generated from filvtk's models and
  effects, and the overrides they make;
- :mod:`.run`: the scene, its simulation and the frame cache (no VTK);
- :mod:`.vtkdata`: the outputs as VTK objects;
- :mod:`.sync`: the Properties panel follows the scene file (client side);
- ``clover_state.py``: a pvpython script (the clover in ParaView, a picture, a state).

They live in this package beside the plugin so that ``PV_PLUGIN_PATH=plugins/paraview``
loads one plugin: ParaView loads every ``.py`` file of that folder, not its sub-folders.
"""
