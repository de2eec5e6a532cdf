"""Sweeps without a cluster: the sweep file, the validation of every point before anything runs,
the sweep folder's --resume/--overwrite rules, the rod's shape classes, the phase diagram's
axes, and the one-line error when dask is not installed."""

from __future__ import annotations

import sys

import numpy as np
import pytest
from conftest import EXAMPLES

import filvtk
from filvtk.cli import main
from filvtk.errors import SceneError
from filvtk.sweeps.plot import michell_axes, plottable
from filvtk.sweeps.shape import classify
from filvtk.sweeps.spec import PointError, load_sweep, to_toml, tomllib, validate

CLOVER = EXAMPLES / "clover.toml"
QUICK = '"grid.points" = 64\n"time.end" = 0.05\n"output.every" = 0.05\n'


def write(tmp_path, text: str, name: str = "s.toml"):
    path = tmp_path / name
    path.write_text(f'base = "{CLOVER}"\n' + text)
    return path


# --- the sweep file ------------------------------------------------------------------------------
def test_grid_points_are_every_combination_the_last_key_fastest(tmp_path):
    path = write(tmp_path, '[parameters]\n"filament.0.twist.total" = [3, 5]\n'
                           'physics.twisting = [0.8, 1.0, 1.2]\n[set]\ntime.end = 0.5\n')
    plan = load_sweep(path, overrides={"grid.points": 64})
    assert plan.mode == "grid" and plan.name == "s" and plan.base == CLOVER.resolve()
    assert [tuple(p.values.values()) for p in plan.points] == [
        (3, 0.8), (3, 1.0), (3, 1.2), (5, 0.8), (5, 1.0), (5, 1.2)]
    assert plan.points[4].overrides == {"time.end": 0.5, "grid.points": 64,
                                        "filament.0.twist.total": 5, "physics.twisting": 1.0}
    assert plan.points[4].label == "0004"
    resolved = plan.resolved(["h"] * 6)
    assert tomllib.loads(to_toml(resolved)) == resolved          # DIR/sweep.toml reads back


def test_zip_points_take_the_lists_side_by_side(tmp_path):
    path = write(tmp_path, 'mode = "zip"\nname = "pair"\n[parameters]\n'
                           '"filament.0.center" = [[-0.4, 0.0, 0.0], [-0.5, 0.0, 0.0]]\n'
                           '"time.dt" = [0.001, 0.002]\n')
    plan = load_sweep(path)
    assert plan.name == "pair"
    assert [p.values for p in plan.points] == [
        {"filament.0.center": [-0.4, 0.0, 0.0], "time.dt": 0.001},
        {"filament.0.center": [-0.5, 0.0, 0.0], "time.dt": 0.002}]


@pytest.mark.parametrize("text, key, words", [
    ('[parameters]\n"time.dt" = [0.1]\n[sett]\n', "sett", "did you mean 'set'"),
    ('mode = "cross"\n[parameters]\n"time.dt" = [0.1]\n', "mode", "'grid'"),
    ('[parameters]\n"time.dt" = 0.1\n', "parameters.time.dt", "non-empty list"),
    ('[parameters]\n"time.dt" = []\n', "parameters.time.dt", "non-empty list"),
    ('mode = "zip"\n[parameters]\n"time.dt" = [0.1, 0.2]\n"time.end" = [1.0]\n',
     "parameters.time.end", "one length"),
    ('[parameters]\n"time.dt" = [0.1]\n[set]\n"time.dt" = 0.2\n', "set.time.dt",
     "also a parameter"),
    ('[set]\n"time.dt" = 0.2\n', "parameters", "required"),
    # one value under two names: the table said 1 and 2, the points ran 2 and 1 (or 3 twice)
    ('mode = "zip"\n[parameters]\n"filament.twist.total" = [1, 2]\n'
     '"filament.0.twist.total" = [2, 1]\n', "parameters.filament.0.twist.total",
     "replaces what the parameter 'filament.twist.total' sets: give it once"),
    ('[parameters]\n"filament.0.twist" = [{total = 1}, {total = 2}]\n[set]\n'
     '"filament.twist.total" = 3\n', "set.filament.twist.total",
     "is replaced by the parameter 'filament.0.twist' (set after it)"),
    ('[parameters]\n"filament.00.twist.total" = [1]\n[set]\n"filament.0.twist" = '
     '{total = 2}\n', "set.filament.0.twist.total", "is replaced by the parameter"),
])
def test_a_mistake_in_the_sweep_file_is_one_line_and_exit_2(tmp_path, capsys, text, key, words):
    path = write(tmp_path, text)
    assert main(["sweep", str(path), "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    # the key and its value; a missing key (no value to show) the key and what it needs
    assert str(path) in err and (f"{key} = " in err or f"{key}: {words}" in err)
    assert words in err and not (tmp_path / "out").exists()


def test_a_parameter_table_and_another_key_of_its_table_are_no_conflict(tmp_path):
    """A table value sets its own keys only (an empty one none): twist = {total} and
    twist.profile both hold; a parameter below a value set before changes part of it (the
    stiffness of an obstacle of the list in [set])."""
    plan = load_sweep(write(tmp_path, '[parameters]\n"filament.0.twist" = [{total = 1}]\n'
                                      '"filament.0.perturbation" = [{}, {amplitude = 0.05}]\n'
                                      '[set]\n"filament.twist.profile" = "sine"\n'
                                      '"filament.0.perturbation.mode" = 3\n'))
    scene = filvtk.load_scene(CLOVER, overrides=plan.points[1].overrides)
    assert scene.filaments[0].properties["twist"] == {"total": 1, "profile": "sine"}
    assert scene.filaments[0].perturbation == (3, 0.05)                  # mode, amplitude
    wall = load_sweep(write(tmp_path, '[parameters]\n"effects.obstacle.0.stiffness" = [50, 99]'
                                      '\n[set]\n"effects.obstacle" = [{kind = "plane", '
                                      'point = [0, 0, -2], normal = [0, 0, 1]}]\n'))
    scenes = [filvtk.load_scene(CLOVER, overrides=p.overrides) for p in wall.points]
    assert [s.effects["obstacle"][0].stiffness for s in scenes] == [50, 99]


def test_a_missing_base_scene_names_it(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text('base = "nowhere.toml"\n[parameters]\n"time.dt" = [0.1]\n')
    assert main(["sweep", str(path)]) == 2
    assert "base = 'nowhere.toml': no such scene file" in capsys.readouterr().err
    (tmp_path / "scenes").mkdir()
    path.write_text('base = "scenes"\n[parameters]\n"time.dt" = [0.1]\n')
    assert main(["sweep", str(path)]) == 2
    assert "base = 'scenes': not a file: give a scene file" in capsys.readouterr().err


# --- every point validated first -----------------------------------------------------------------
def test_a_bad_point_is_exit_2_naming_the_point_key_and_value_before_anything_runs(
        tmp_path, capsys):
    path = write(tmp_path, '[parameters]\n"filament.0.twist.total" = [3, 2.5, 4]\n[set]\n'
                 + QUICK)
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1
    assert "point 0001 (filament.0.twist.total = 2.5)" in err
    assert "twist.total = 2.5" in err and "must be an integer" in err
    assert not out.exists()                                # nothing ran, nothing written
    with pytest.raises(PointError) as info:
        validate(load_sweep(path))
    assert info.value.point == 1 and info.value.value == 2.5


def test_a_misspelt_scene_key_in_a_parameter_names_the_point(tmp_path):
    path = write(tmp_path, '[parameters]\n"physics.bendng" = [1.0]\n[set]\n' + QUICK)
    with pytest.raises(PointError, match=r"point 0000 \(physics.bendng = 1.0\): "
                                         r"physics.bendng = 1.0: unknown key.*'bending'"):
        validate(load_sweep(path))


# --- the sweep folder ----------------------------------------------------------------------------
def test_a_folder_holding_a_sweep_needs_resume_or_overwrite(tmp_path):
    path = write(tmp_path, '[parameters]\n"physics.twisting" = [1.0]\n[set]\n' + QUICK)
    out = tmp_path / "out"
    with pytest.raises(SceneError, match="nothing to resume"):
        filvtk.sweep(path, out, resume=True)
    out.mkdir()
    (out / "sweep.toml").write_text('name = "another"\n')
    with pytest.raises(SceneError, match="holds a sweep already: --resume continues it"):
        filvtk.sweep(path, out)
    with pytest.raises(SceneError, match="is a different sweep"):
        filvtk.sweep(path, out, resume=True)


def test_without_dask_a_line_says_what_to_install(tmp_path, capsys, monkeypatch):
    monkeypatch.setitem(sys.modules, "distributed", None)      # import distributed fails
    path = write(tmp_path, '[parameters]\n"physics.twisting" = [1.0]\n')
    assert main(["sweep", str(path)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "pip install 'filvtk[sweep]'" in err
    assert "dask[distributed]" in err


# --- shape classes -------------------------------------------------------------------------------
A = 2 * np.pi * np.arange(256) / 256


def _plectoneme():
    """Two strands wound round each other along x: an elongated loop twisted about its axis."""
    x, y0 = 2.5 * np.cos(A), 0.3 * np.sin(A)
    return np.c_[x, y0 * np.cos(3 * x), y0 * np.sin(3 * x)]


@pytest.mark.parametrize("X, writhe, shape, crossings, lobes", [
    (np.c_[np.cos(A), np.sin(A), 0 * A], 0.0, "circle", 0, 0),
    (np.c_[np.cos(A), np.sin(A), 0.01 * np.cos(2 * A)], 0.001, "circle", 0, 0),
    (np.c_[np.cos(A), np.sin(A), 0.3 * np.cos(2 * A)], 0.3, "other", 0, 0),    # a saddle
    (np.c_[np.cos(A), np.sin(2 * A) / 2, 0.3 * np.sin(A)], 1.0, "figure8", 1, 2),
    (np.c_[(1 + 0.4 * np.cos(3 * A)) * np.cos(2 * A), (1 + 0.4 * np.cos(3 * A)) * np.sin(2 * A),
           0.1 * np.sin(3 * A)], 2.7, "clover", 3, 3),
    (_plectoneme(), 2.9, "plectoneme", 4, 2),
])
def test_shape_classes_of_model_curves(X, writhe, shape, crossings, lobes):
    got = classify(X, writhe)
    assert (got.shape, got.crossings, got.lobes) == (shape, crossings, lobes)
    rotated = X @ np.linalg.qr(np.random.default_rng(1).normal(size=(3, 3)))[0]
    assert classify(rotated + 5.0, writhe).shape == shape     # any position and orientation


# --- the phase diagram's axes --------------------------------------------------------------------
@pytest.mark.parametrize("params, drawn, michell", [
    ('"filament.0.twist.total" = [1, 2]\n"physics.twisting" = [0.5, 1.0]', True,
     (0, "physics.twisting")),
    ('"physics.bending" = [0.5, 1.0]\n"filament.twist.total" = [1, 2]', True,
     (1, "physics.bending")),
    ('"filament.0.twist.profile" = ["sine", "localized"]\n"filament.0.twist.total" = [3, 5]',
     True, None),
    ('"filament.0.center" = [[0.0, 0.0, 0.0]]\n"time.dt" = [0.001]', False, None),
    ('"time.dt" = [0.001, 0.002]', False, None),
])
def test_which_sweeps_get_a_phase_diagram_and_a_michell_threshold(tmp_path, params, drawn,
                                                                  michell):
    plan = load_sweep(write(tmp_path, f"[parameters]\n{params}\n"))
    assert plottable(plan) == drawn
    if drawn:
        assert michell_axes(plan) == michell
