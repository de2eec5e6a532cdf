"""The dashboard's file-system boundary: everything it reads or writes goes through here.

:class:`DataDir` confines paths to the served data directory: a path given by the page must be
relative, must not contain ``..``, and must resolve (following links) inside the directory;
anything else is refused with a one-line :class:`~filvtk.errors.SceneError`.  The bundled
example scenes are the only files read from elsewhere, and they are listed here, not named by
the page.
"""

from __future__ import annotations

import os
import re
from pathlib import Path, PurePosixPath

from ..errors import SceneError

__all__ = ["DataDir", "Example", "bundled_examples", "EXAMPLES_DIR", "FEATURED", "safe_name"]

#: the repository's example scenes (present in a source checkout or an editable install)
EXAMPLES_DIR = Path(__file__).resolve().parents[2] / "examples"
#: listed first, in this order, when present
FEATURED = ("clover", "plectoneme", "thesis_curve", "vortex_pair")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")
_MARKERS = ("scene.toml", "diagnostics.csv", "centerline.pvd", "sweep.csv")


def safe_name(name: str, what: str = "name") -> str:
    """``name`` if it is a plain folder or file name (letters, digits, ``_.-``; no leading dot).

    Raises
    ------
    SceneError
        otherwise (key ``what``).
    """
    if not isinstance(name, str) or not _NAME.match(name) or ".." in name:
        raise SceneError("must be a plain name: letters, digits, '_', '-', '.', at most 64, "
                         "not starting with '.'", key=what, value=name)
    return name


class Example:
    """A bundled example scene: ``name`` (the file's stem), ``title`` and ``path``."""

    def __init__(self, path: Path):
        self.path = path
        self.name = path.stem
        self.title = path.stem.replace("_", " ")

    def __repr__(self) -> str:
        return f"Example({self.name!r})"


def bundled_examples(folder: Path = EXAMPLES_DIR) -> list[Example]:
    """Every ``*.toml`` of the examples folder, the featured ones first, then by name."""
    if not folder.is_dir():
        return []
    found = {p.stem: Example(p) for p in sorted(folder.glob("*.toml")) if p.is_file()}
    first = [found.pop(name) for name in FEATURED if name in found]
    return first + [found[k] for k in sorted(found)]


class DataDir:
    """The served data directory (created if missing).

    Parameters
    ----------
    root : the directory; every path the dashboard touches is inside it
    """

    def __init__(self, root: str | os.PathLike):
        root = Path(root).expanduser()
        try:
            root.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise SceneError(f"cannot create the data folder ({err.strerror or err})",
                             key="--data", value=str(root)) from err
        self.root = root.resolve()

    def resolve(self, relative: str, must_exist: bool = False) -> Path:
        """The absolute path of ``relative`` (POSIX, relative to the data directory).

        Raises
        ------
        SceneError
            ``key="path"`` for an absolute path, a ``..`` component, a backslash or NUL, a path
            that resolves (through links) outside the data directory, or (``must_exist``) a
            missing one.
        """
        def refuse(why: str):
            return SceneError(f"refused: {why}", file=None, key="path", value=relative)

        if not isinstance(relative, str) or "\x00" in relative or "\\" in relative:
            raise refuse("not a plain relative path")
        pure = PurePosixPath(relative)
        if pure.is_absolute() or relative.startswith("~"):
            raise refuse("absolute paths are not allowed; give a path inside the data folder")
        if ".." in pure.parts:
            raise refuse("'..' is not allowed; give a path inside the data folder")
        path = (self.root / pure).resolve()
        if path != self.root and self.root not in path.parents:
            raise refuse("it leads outside the data folder")
        if must_exist and not path.exists():
            raise refuse("no such file or folder in the data folder")
        return path

    def relative(self, path: Path) -> str:
        """``path`` (inside the data directory) relative to it, POSIX style."""
        return path.resolve().relative_to(self.root).as_posix()

    def contains(self, path: str | os.PathLike) -> bool:
        """Whether ``path`` resolves inside the data directory."""
        p = Path(path).resolve()
        return p == self.root or self.root in p.parents

    def output_folders(self) -> list[str]:
        """The output folders directly under the data directory (or one level deeper), by
        name; links leading out of it are skipped."""
        found = []
        for depth in ("*", "*/*"):
            for p in sorted(self.root.glob(depth)):
                if p.is_dir() and self.contains(p) and any((p / m).exists() for m in _MARKERS) \
                        and not any(part.startswith(".") for part in p.relative_to(self.root)
                                    .parts):
                    found.append(p.relative_to(self.root).as_posix())
        return found

    def check_curve_files(self, raw: dict, scene_dir: Path, source: str | None = None) -> None:
        """Refuse a scene whose ``shape = "file"`` filaments name a file outside the data
        directory (paths relative to ``scene_dir``), before anything reads it.  ``source``
        names the scene in the error."""
        filaments = raw.get("filament", [])
        filaments = [filaments] if isinstance(filaments, dict) else filaments
        if not isinstance(filaments, list):
            return                              # the scene validation reports it
        for i, fil in enumerate(filaments):
            if isinstance(fil, dict) and fil.get("shape") == "file":
                value = fil.get("path")
                path = Path(str(value)).expanduser()
                path = path if path.is_absolute() else scene_dir / path
                if not isinstance(value, str) or not self.contains(path):
                    raise SceneError("refused: the curve file must be inside the data folder",
                                     file=source, key=f"filament[{i}].path", value=value)
