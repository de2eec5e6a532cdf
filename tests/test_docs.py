"""Documentation that is generated from the code must be current."""

from conftest import ROOT

from filvtk.scene import reference


def test_scene_key_reference_is_current():
    text = (ROOT / "docs" / "scenes.md").read_text()
    assert reference() in text, "regenerate docs/scenes.md from filvtk.scene.reference()"
