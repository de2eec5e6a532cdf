"""The layers of filvtk: no import circle among its modules, and a core without VTK.

The graph is read from the source with :mod:`ast`: every ``import`` and ``from ... import`` of a
``filvtk`` module, at module level or inside a function (a lazy import is a dependency too),
but not those under ``if TYPE_CHECKING:`` (they never run).  ``from P import name`` is an arrow
to the submodule ``P.name`` when there is one, else to ``P``; importing ``P.Q.m`` also runs the
package ``P.Q`` (its ``__init__``), so it is an arrow to that package too, unless the importer
is inside it.  Nothing is allowed to close a circle.
"""

from __future__ import annotations

import ast
import importlib.util
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "filvtk"

#: the numerical core: what a model needs to step, and the frames it makes
CORE = ("filvtk.spectral", "filvtk.curve", "filvtk.models", "filvtk.effects",
        "filvtk.timesteppers", "filvtk.frame", "filvtk.mesh")


def module_name(path: Path) -> str:
    parts = path.relative_to(ROOT).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def modules() -> dict[str, Path]:
    """Every module of the package: dotted name -> file."""
    return {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}


def _type_checking_only(node: ast.If) -> bool:
    test = node.test
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or \
        (isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


def _imports(tree: ast.AST, type_checking: bool = False):
    """The Import and ImportFrom nodes of a tree, at any depth (in ``if TYPE_CHECKING:``
    blocks only with ``type_checking``)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, ast.If) and _type_checking_only(node) and not type_checking:
            stack.extend(node.orelse)
            continue
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            yield node
        stack.extend(ast.iter_child_nodes(node))


def _targets(name: str, path: Path, node, known) -> set[str]:
    """The filvtk modules one import statement of module ``name`` (file ``path``) imports."""
    if isinstance(node, ast.Import):
        found = {alias.name for alias in node.names}
    else:
        if node.level:
            package = name.split(".") if path.name == "__init__.py" else name.split(".")[:-1]
            package = package[:len(package) - node.level + 1]
            base = ".".join(package + ([node.module] if node.module else []))
        else:
            base = node.module or ""
        found = {f"{base}.{alias.name}" if f"{base}.{alias.name}" in known else base
                 for alias in node.names}
    for target in list(found):                  # the packages above a target run first
        parts = target.split(".")
        for i in range(1, len(parts)):
            package = ".".join(parts[:i])
            if not (name == package or name.startswith(package + ".")):
                found.add(package)
    return {t for t in found if t in known and t != name}


def import_graph(type_checking: bool = False) -> dict[str, set[str]]:
    """Module -> the filvtk modules it imports (see the module docstring); with
    ``type_checking``, also those imported only for type checkers."""
    known = modules()
    graph = {}
    for name, path in known.items():
        tree = ast.parse(path.read_text(), str(path))
        graph[name] = set()
        for node in _imports(tree, type_checking):
            graph[name] |= _targets(name, path, node, known)
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One circle of ``graph`` as [a, b, ..., a], or None (depth-first search)."""
    state: dict[str, int] = {}                  # 1: on the current path, 2: done
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state and (cycle := visit(nxt)):
                return cycle
        path.pop()
        state[node] = 2
        return None

    for start in sorted(graph):
        if start not in state and (cycle := visit(start)):
            return cycle
    return None


def reachable(graph: dict[str, set[str]], start: str) -> set[str]:
    seen, todo = set(), [start]
    while todo:
        for nxt in graph.get(todo.pop(), ()):
            if nxt not in seen:
                seen.add(nxt)
                todo.append(nxt)
    return seen


@pytest.fixture(scope="module")
def graph():
    return import_graph()


# --------------------------------------------------------------------------- the graph
def test_the_graph_holds_lazy_imports_and_leaves_out_type_checking_ones(graph):
    """The reader sees what a circle would be made of: function-level imports (Frame.to_pyvista's
    mesh, run's checkpoints), ``from . import`` of a name or a submodule, and not the
    ``TYPE_CHECKING`` imports of Frame in the output modules."""
    assert graph["filvtk.frame"] == {"filvtk.mesh"}
    assert {"filvtk.output.checkpoint", "filvtk.output.loop", "filvtk.output"} \
        <= graph["filvtk.simulation"]
    assert graph["filvtk.output.loop"] >= {"filvtk.output.background"}
    assert graph["filvtk.output.background"] >= {"filvtk.output"}
    assert "filvtk.bench.rod_case" in graph["filvtk.bench.hard_cases"]      # from . import x
    for name in ("filvtk.output", "filvtk.output.background", "filvtk.output.h5",
                 "filvtk.output.vtk_series"):
        assert "filvtk.frame" not in graph[name]
        assert "filvtk.frame" in import_graph(type_checking=True)[name]


def test_find_cycle_finds_a_circle_and_only_a_circle():
    assert find_cycle({"a": {"b"}, "b": {"c", "d"}, "c": set(), "d": set()}) is None
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"b"}}) == ["b", "c", "b"]
    assert find_cycle({"a": {"a"}}) == ["a", "a"]


@pytest.mark.parametrize("back", [("filvtk.output.checkpoint", "filvtk.simulation"),
                                  ("filvtk.mesh", "filvtk.frame"),
                                  ("filvtk.bench.options", "filvtk.bench.stability")])
def test_each_former_circle_would_be_found(graph, back):
    """Put back one arrow of the circles that were (checkpoints, meshes, bench options)."""
    closed = {name: set(targets) for name, targets in graph.items()}
    closed[back[0]].add(back[1])
    cycle = find_cycle(closed)
    assert cycle is not None and set(back) <= set(cycle)


# --------------------------------------------------------------------------- the layers
def test_no_import_circle_among_filvtk_modules(graph):
    assert len(graph) > 40                      # every module was read
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


def test_the_core_imports_nothing_of_the_output_layer(graph):
    core = [name for name in graph if name.startswith(CORE)]
    assert len(core) > 10
    for name in core:
        above = sorted(m for m in reachable(graph, name) if m.startswith("filvtk.output"))
        assert not above, f"{name} imports {above}"


PROBE = """
import json, sys
import filvtk.frame, filvtk.mesh, filvtk.simulation
from filvtk import Simulation, load_scene
from filvtk.mesh import centerline_mesh, tube_mesh
from filvtk.output.checkpoint import write_checkpoint

scene = load_scene("examples/clover.toml", overrides={"time.end": 0.02})
sim = Simulation(scene, progress=False)
frame = list(sim.frames())[-1]
tube_mesh(centerline_mesh(frame), frame)
write_checkpoint(sys.argv[1], sim.state_dict(), frame.time)
loaded = sorted({m.split(".")[0] for m in sys.modules} & {"vtk", "vtkmodules", "pyvista"})
frame.to_pyvista(tube=True)
after = sorted({m.split(".")[0] for m in sys.modules} & {"vtk", "vtkmodules", "pyvista"})
print(json.dumps([loaded, after]))
"""


def test_the_core_and_the_simulation_import_no_vtk(tmp_path):
    """In a fresh interpreter: the frame, its meshes, the simulation stepping the clover and a
    checkpoint import neither VTK nor pyvista; Frame.to_pyvista imports them."""
    out = subprocess.run([sys.executable, "-c", PROBE, str(tmp_path / "checkpoint.h5")],
                         cwd=ROOT, capture_output=True, text=True, check=True).stdout
    loaded, after = json.loads(out.splitlines()[-1])
    assert loaded == []
    assert {"pyvista", "vtkmodules"} <= set(after)
    assert (tmp_path / "checkpoint.h5").stat().st_size > 0


SCIPY_PROBE = """
import json, sys
from filvtk import Simulation, jit, load_scene

SCIPY = ("scipy.spatial", "scipy.fft", "scipy.linalg", "scipy")
sim = Simulation(load_scene("examples/clover.toml", overrides={"time.end": 0.3}), progress=False)
frames = list(sim.frames())
assert sim.model.effects[0].rebuilds > 0                  # the neighbour search ran
loaded = sorted(m for m in SCIPY if m in sys.modules)

import numba, numpy as np                                 # a compiled function of the user's
a, b = np.arange(6.0).reshape(2, 3), np.arange(3.0)
dot = numba.njit(lambda a, b: np.dot(a, b))(a, b)         # BLAS: scipy.linalg imported now
conv = numba.njit(lambda a, b: np.convolve(a, b))(b, b)   # numba's loop
print(json.dumps([jit.backend(), loaded, (dot - a @ b).tolist(),
                  (conv - np.convolve(b, b)).tolist(), "scipy.linalg" in sys.modules]))
"""


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba not installed")
def test_a_compiled_clover_imports_no_scipy():
    """With numba the contact's neighbour search is compiled, rocket-fft leaves scipy.fft alone
    and numba's numpy functions are imported without scipy.linalg: a clover run does not import
    scipy.spatial (0.3-0.5 s), scipy.fft (0.25 s) or scipy.linalg (0.13 s), nor scipy itself
    (numba's import checks its version: 15 ms).  A compiled function of the process that calls
    np.dot still gets BLAS, and np.convolve is right."""
    out = subprocess.run([sys.executable, "-c", SCIPY_PROBE], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    backend, loaded, dot, conv, linalg_after = json.loads(out.splitlines()[-1])
    assert dot == [0.0, 0.0] and conv == [0.0] * 5 and linalg_after
    assert backend == "numba" and loaded == []


NUMBA_CONFIG_PROBE = """
import json, sys
from filvtk import jit

jit._import_numba()
import numba
print(json.dumps([numba.config.CACHE_DIR, "yaml" in sys.modules]))
"""


@pytest.mark.skipif(importlib.util.find_spec("numba") is None, reason="numba not installed")
def test_a_numba_config_file_is_still_read(tmp_path):
    """numba, imported without scipy, still reads a working directory's .numba_config.yaml."""
    (tmp_path / ".numba_config.yaml").write_text(f"cache_dir: {tmp_path / 'cache'}\n")
    out = subprocess.run([sys.executable, "-c", NUMBA_CONFIG_PROBE], cwd=tmp_path,
                         env=dict(os.environ, PYTHONPATH=str(ROOT)), capture_output=True,
                         text=True, check=True).stdout
    assert json.loads(out.splitlines()[-1]) == [str(tmp_path / "cache"), True]


RUN_PROBE = """
import json, sys
from filvtk.cli import main

code = main(["run", "examples/clover.toml", "--set", "time.end=0.2", "--out", sys.argv[1],
             "--quiet"])
print(json.dumps([code, sorted(m for m in ("xml.sax", "urllib.request", "ssl",
                                         "xml.etree.ElementTree", "h5py") if m in sys.modules)]))
"""


def test_a_run_with_its_output_imports_no_xml_sax_urllib_ssl_or_h5py(tmp_path):
    """The .vtp writer quotes its attributes itself: ``xml.sax.saxutils`` would import
    ``urllib.request`` and ``ssl`` (20 ms of every run's start); ElementTree, which only the
    reading of a .pvd needs (a resumed run), is imported there (5 ms); and h5py (60 ms, 10 MiB)
    only by the writer process, which writes state.h5 and the checkpoints, or by a resumed
    run's cutting back of its state.h5."""
    out = subprocess.run([sys.executable, "-c", RUN_PROBE, str(tmp_path / "run")], cwd=ROOT,
                         capture_output=True, text=True, check=True).stdout
    code, loaded = json.loads(out.splitlines()[-1])
    assert code == 0 and (tmp_path / "run" / "tube.pvd").is_file()
    assert (tmp_path / "run" / "state.h5").is_file() and loaded == []


def test_dir_of_the_package_lists_the_lazy_public_names_without_importing_them():
    """Tab completion (IPython, Jupyter) sees the public API; listing it imports nothing."""
    code = ("import json, sys, filvtk; names = dir(filvtk); "
            "print(json.dumps([names, 'filvtk.simulation' in sys.modules]))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True,
                         check=True).stdout
    names, imported = json.loads(out)
    import filvtk

    assert set(filvtk.__all__) <= set(names) and "__version__" in names
    assert not imported


def test_the_documented_module_path_of_scene_from_dict_works_after_import_filvtk():
    """docs/interface.md names ``filvtk.scene.scene_from_dict``: after ``import filvtk`` alone
    that was an AttributeError (the submodule was an attribute only once imported)."""
    code = ("import filvtk; s = filvtk.scene.scene_from_dict({'model': 'curvature_flow', "
            "'filament': [{'shape': 'circle'}]}); print(s.model)")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True,
                         text=True, check=True).stdout
    assert out.strip() == "curvature_flow"
