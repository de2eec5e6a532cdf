"""Documentation that is generated from the code must be current."""

from conftest import ROOT

from filvtk.keys import PAGE, reference


def test_scene_key_reference_is_current():
    text = (ROOT / "docs" / "scenes.md").read_text()
    assert text == PAGE + reference() + "\n", \
        "regenerate it: filvtk keys --markdown > docs/scenes.md"
