"""Hostile input, generated: every scene key with values of the wrong type, NaN, inf, negative,
zero, huge and empty where its schema forbids them; unknown keys at every level; broken TOML;
bad curve files; bad scene paths.  Each must be exit 2 with one line on stderr naming the
file, no traceback, the same line from ``filvtk validate`` and ``filvtk run``, and nothing
written by the run.

The keys come from the schema itself (scene.COMMON, scene.FILAMENT, shapes.SHAPES, each
model's and each effect's declarations), so a key added later is fuzzed too.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest
from conftest import EXAMPLES

from filvtk import cli
from filvtk.parts import EFFECTS, MODELS, accepted_effects
from filvtk.scene import COMMON, FILAMENT
from filvtk.schema import walk
from filvtk.shapes import PERIODIC_SHAPES, SHAPES

#: a short run of each model's base scene (fast to build, few steps if it were good)
SHORT = ["time.end=0.02", "output.every=0.01", "output.checkpoint_every=0.01"]
BASES = {
    "curvature_flow": ("thesis_curve.toml", ["grid.points=64", "time.dt=0.001", *SHORT]),
    "kirchhoff": ("clover.toml", ["grid.points=64", "time.dt=0.001", *SHORT]),
    "vortex": ("vortex_pair.toml", ["grid.points=128", "time.dt=0.001", *SHORT]),
}
#: the values of a shape's required keys, to fuzz its other keys
REQUIRED = {"points": {"points": "[[0, 0, 0], [1, 0, 0.2], [1, 1, 0], [0, 1, 0.2]]"},
            "file": {"path": '"curve.csv"'}}

WRONG_TYPE = {"float": ['"fast"', "true", "[1.0]", "{ a = 1 }"],
              "int": ["1.5", '"ten"', "false"],
              "bool": ['"yes"', "1"],
              "str": ["3", "[]", '""', '"   "'],
              "choice": ['"nope"', "7"],
              "vector": ['"x"', "[]", "[1.0]", '["a", "b", "c"]', "[1, 2, 3, 4]"],
              "coeffs": ["[]", "[1.0, 2.0]", '["a"]', "1.0"],
              "points": ["[]", "[[0, 0, 0]]", '"x"', "[[0, 0], [1, 0], [1, 1], [0, 1]]"],
              "formats": ["[]", '["xdmf"]', '["h5", "h5"]', '"h5"'],
              "pairs": ["[]", "[[-1.0, 1.0]]", "[[1.0]]", "3"],
              "matrix": ["[]", "[[1]]"]}
NUMERIC = {"float", "int", "vector", "coeffs", "points", "pairs", "matrix"}


def _keys():
    """(model, dotted override, Key, extra overrides) of every key a scene of a model has."""
    out = [("curvature_flow", name, key, []) for name, key in walk(COMMON) if name != "model"]
    out += [("curvature_flow", f"filament.0.{name}", key, []) for name, key in walk(FILAMENT)]
    for model in BASES:                           # the common keys once, the models' each
        cls = MODELS.get(model)
        for name, key in walk(cls.physics, "physics."):
            out.append((model, name, key, []))
        for name, key in walk(cls.time_keys, "time."):
            out.append((model, name, key, []))
        for name, key in walk(cls.filament_keys, "filament.0."):
            out.append((model, name, key, []))
        for effect in accepted_effects(model):
            for name, key in walk(EFFECTS.get(effect).table(), f"effects.{effect}."):
                out.append((model, name, key, []))
    for shape, schema in SHAPES.items():          # the shapes' keys, on a curve
        base = [f'filament.0.shape="{shape}"'] + [f"filament.0.{k}={v}" for k, v in
                                                   REQUIRED.get(shape, {}).items()]
        for name, key in walk(schema, "filament.0."):
            out.append(("curvature_flow", name, key, base))
    for name, key in walk(PERIODIC_SHAPES["helix"], "filament.0."):
        out.append(("vortex", name, key, ['filament.0.shape="helix"']))
    return out


def _bad_values(key) -> list[str]:
    """TOML values the key's schema must refuse."""
    kind = key.kind
    values = list(WRONG_TYPE.get(kind, ['"x"']))
    if kind in NUMERIC:
        scalar = kind in ("float", "int")
        wrap = (lambda v: v) if scalar else \
            (lambda v: f"[{v}, 0, 0]" if kind == "vector" and key.size == 3 else
             f"[{v}, 1]" if kind == "vector" else f"[{v}]" if kind == "coeffs" else None)
        for special in ("nan", "inf", "-inf"):
            if wrap(special) is not None:
                values.append(wrap(special))
        if key.low is not None:
            for v in (key.low - 1, key.low) if key.strict else (key.low - 1,):
                v = int(v) if kind == "int" else float(v)
                if wrap(repr(v)) is not None:
                    values.append(wrap(repr(v)))
        if key.high is not None and scalar:
            values.append(repr(int(key.high) + 1 if kind == "int" else key.high * 10 + 1))
    return values


def _cases():
    cases = []
    for model, name, key, extra in _keys():
        for value in _bad_values(key):
            cases.append((f"{model}:{name}={value}", model, None, [*extra, f"{name}={value}"]))
    huge = {"grid.points=1000000000": "curvature_flow", "grid.points=200000000": "kirchhoff",
            "time.end=1e300": "curvature_flow", "time.dt=1e-300": "kirchhoff",
            "output.tube.sides=1000000000000": "curvature_flow",
            "output.tube.radius=1e300": "kirchhoff",
            "filament.0.radius=1e300": "kirchhoff", "filament.0.scale=1e300": "curvature_flow",
            "filament.0.perturbation.amplitude=1e300": "kirchhoff",
            "filament.0.perturbation.mode=1000000000": "curvature_flow",
            "filament.0.perturbation.amplitude=0.02": "curvature_flow",
            "filament.0.twist.total=1e300": "kirchhoff",
            "physics.bending=1e300": "kirchhoff", "physics.drag.translational=1e-300": "kirchhoff",
            "filament.0.circulation=1e300": "vortex", "filament.0.center=[1e300, 0, 0]":
                "vortex", "filament.0.pitch=1e300": "vortex",
            "effects.contact.stiffness=1e300": "kirchhoff"}
    for item, model in huge.items():
        if "perturbation" not in item:
            cases.append((f"{model}:huge:{item}", model, None, [item]))
    cases.append(("curvature_flow:huge:unresolved perturbation", "curvature_flow", None,
                  ["filament.0.perturbation.mode=1000000000",
                   "filament.0.perturbation.amplitude=0.02"]))
    tables = {"": "bogus = 1", "grid": "[grid]\nbogus = 1", "time": "[time]\nbogus = 1",
              "output": "[output]\nbogus = 1", "output.tube": "[output.tube]\nbogus = 1",
              "physics": "[physics]\nbogus = 1", "effects": "[effects]\nbogus = 1",
              "effects.contact": "[effects.contact]\nbogus = 1"}
    for where, text in tables.items():
        for model in BASES:
            cases.append((f"{model}:unknown key in [{where}]", model, text, []))
    for model in BASES:
        cases.append((f"{model}:unknown key in [[filament]]", model, None,
                      ["filament.0.bogus=1"]))
        cases.append((f"{model}:unknown dotted key", model, None, ["bogus.deep.key=1"]))
    for what, text in BROKEN_TOML.items():
        cases.append((f"toml:{what}", "curvature_flow", text, "replace"))
    for what, (name, content) in BAD_CURVES.items():
        cases.append((f"curve file:{what}", "curvature_flow", None,
                      ['filament.0.shape="file"', f'filament.0.path="{name}"'], content))
    return cases


BROKEN_TOML = {
    "unclosed table": "[time\ndt = 0.1\n",
    "missing value": "[time]\ndt =\n",
    "duplicate key": "[time]\ndt = 0.1\ndt = 0.2\n",
    "duplicate table": "[time]\n[time]\n",
    "bad string": 'name = "unterminated\n',
    "bare word": "[grid]\npoints = many\n",
    "nested 2000 deep": "a = " + "[" * 2000 + "]" * 2000 + "\n",
    "inline tables 500 deep": "a = " + "{b = " * 500 + "1" + "}" * 500 + "\n",
    "control character": "name = \"a\x01b\"\n",
    "binary": "\x00\x01\x02\x03 junk",
    "filament not a table": "filament = 3\n",
    "filament list of numbers": "filament = [1, 2]\n",
    "time not a table": "time = 0.1\n",
    "empty filament list": "filament = []\n",
    "two bases for a model of one": 'model = "curvature_flow"\n[[filament]]\nshape = "circle"\n'
                                    '[[filament]]\nshape = "circle"\n',
    "no filament": 'model = "curvature_flow"\n',
    "unknown model": 'model = "rod"\n[[filament]]\nshape = "circle"\n',
    "effects of another model": '[[filament]]\nshape = "circle"\n[effects.contact]\n',
}

_ring = 2 * np.pi * np.arange(40) / 40
_CIRCLE = "\n".join(f"{math.cos(a)} {math.sin(a)} 0" for a in _ring)
BAD_CURVES = {
    "empty": ("c.vtp", b""),
    "garbage vtp": ("c.vtp", b"\x00\x01 not a vtk file"),
    "garbage vtk": ("c.vtk", b"# vtk DataFile Version 3.0\ngarbage"),
    "1e300 coordinates": ("c.xyz", "\n".join(f"{1e300 * math.cos(a)} {math.sin(a)} 0"
                                             for a in _ring).encode()),
    "NaN coordinates": ("c.csv", ("nan,0,0\n" + _CIRCLE.replace(" ", ",")).encode()),
    "two points": ("c.txt", b"0 0 0\n1 0 0\n"),
    "all points equal": ("c.txt", b"1 2 3\n" * 20),
    "a line of two numbers": ("c.txt", (_CIRCLE + "\n1 2\n").encode()),
    "words": ("c.csv", b"x,y,z\n0,0,0\nnorth,east,up\n"),
    "not UTF-8": ("c.txt", b"\xff\xfe\x00 1 2 3"),
    "only a header": ("c.csv", b"x,y,z\n"),
    "no line cells": ("c.vtk", b"# vtk DataFile Version 3.0\nc\nASCII\nDATASET POLYDATA\n"
                               b"POINTS 4 double\n0 0 0\n1 0 0\n1 1 0\n0 1 0\n"),
    "empty stl": ("c.stl", b""),
    "stl without facets": ("c.stl", b"solid x\nendsolid x\n"),
    "off without content": ("c.off", b"hello\n"),
    "a folder": ("sub", None),
    "missing": ("nope.vtp", "missing"),
}


CASES = _cases()


def _scene(tmp_path: Path, model: str, text: str | None, mode) -> str:
    """The base scene of ``model`` (or ``text`` added to it / replacing it) in tmp_path."""
    base = (EXAMPLES / BASES[model][0]).read_text()
    body = text if mode == "replace" else base + ("\n" + text + "\n" if text else "")
    path = tmp_path / "scene.toml"
    path.write_bytes(body.encode("utf-8", "surrogateescape"))
    (tmp_path / "curve.csv").write_text(_CIRCLE)
    return str(path)


def _lines(capsys) -> tuple[str, str]:
    captured = capsys.readouterr()
    return captured.out, captured.err


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_bad_input_is_one_line_exit_2_from_validate_and_run(tmp_path, capsys, case):
    name, model, text, sets, *content = case
    mode = "replace" if sets == "replace" else None
    sets = [] if mode else sets
    if content:
        file, data = BAD_CURVES[name.split(":", 1)[1]]
        if data is None:
            (tmp_path / file).mkdir()
        elif data != "missing":
            (tmp_path / file).write_bytes(data)
    scene = _scene(tmp_path, model, text, mode)
    options = [x for s in [*BASES[model][1], *sets] for x in ("--set", s)]
    code = cli.main(["validate", scene, *options])
    out, err = _lines(capsys)
    assert code == 2, (out, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert lines[0].startswith(f"filvtk: error: {scene}"), lines[0]
    target = tmp_path / "out"
    code_run = cli.main(["run", scene, "--out", str(target), "--quiet", *options])
    assert (code_run, _lines(capsys)[1]) == (code, err)
    assert not target.exists()


def _extreme_cases():
    """Values a key's schema allows but that are far from 1: (id, model, overrides)."""
    cases = []
    for model, name, key, extra in _keys():
        if key.kind != "float" or name.startswith(("time.", "output.")):
            continue
        values = ["1e99", "1e-99"] + ([] if key.low is not None else ["-1e99"])
        for value in values:
            cases.append((f"{model}:{name}={value}", model, [*extra, f"{name}={value}"]))
    cases.append(("kirchhoff:effects.contact.exclude=1000000000", "kirchhoff",
                  ["effects.contact.exclude=1000000000"]))
    return cases


EXTREME = _extreme_cases()


@pytest.mark.parametrize("case", EXTREME, ids=[c[0] for c in EXTREME])
def test_extreme_legal_values_end_cleanly(tmp_path, capsys, monkeypatch, case):
    """Legal but far from 1: a run, a bad scene (the same line from validate) or an unstable
    run; never a traceback, at most one line."""
    monkeypatch.setenv("FILVTK_BACKGROUND_OUTPUT", "0")        # short runs: no writer process
    _, model, sets = case
    scene = _scene(tmp_path, model, None, None)
    options = [x for s in [*BASES[model][1], *sets] for x in ("--set", s)]
    code = cli.main(["validate", scene, *options])
    _, err = _lines(capsys)
    assert code in (0, 2) and "Traceback" not in err and len(err.strip().splitlines()) <= 1
    code_run = cli.main(["run", scene, "--out", str(tmp_path / "out"), "--quiet", *options])
    _, err_run = _lines(capsys)
    assert "Traceback" not in err_run and len(err_run.strip().splitlines()) <= 1, err_run
    assert code_run in (0, 2, 3) and (code_run == 2) == (code == 2), (code, code_run, err_run)
    if code == 2:
        assert err_run == err


def test_the_generator_covers_every_key_and_at_least_150_inputs():
    assert len(CASES) >= 150
    fuzzed = {c[0].split(":", 1)[1].split("=", 1)[0] for c in CASES}
    for _, name, _, _ in _keys():
        assert name in fuzzed, name


@pytest.mark.parametrize("path", ["/dev/zero", "/dev/urandom", "fifo", "folder", "missing",
                                  "big", "nul", "latin-1"])
def test_a_scene_path_that_is_not_a_scene_is_one_line_exit_2(tmp_path, capsys, path):
    special = {"fifo": lambda p: os.mkfifo(p), "folder": lambda p: p.mkdir(),
               "big": lambda p: p.write_text("# " + "x" * (2 << 20) + "\n"),
               "nul": lambda p: p.write_bytes(b"\x00" * 100),
               "latin-1": lambda p: p.write_bytes("name = 'caf\xe9'\n".encode("latin-1"))}
    target = Path(path) if path.startswith("/") else tmp_path / f"{path}.toml"
    if path in special:
        special[path](target)
    for command in (["validate"], ["run", "--out", str(tmp_path / "o"), "--quiet"],
                    ["info"]):
        code = cli.main([command[0], str(target), *command[1:]])
        err = _lines(capsys)[1]
        assert code == 2 and len(err.strip().splitlines()) == 1, (command, err)
        assert "Traceback" not in err and str(target) in err
    assert not (tmp_path / "o").exists()
