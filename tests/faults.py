"""Helpers of the fault tests: what a consistent output folder is, and the same folder twice.

A folder is *consistent* (:func:`consistent`) when no temporary file is left, every ``.pvd``
entry names a ``.vtp`` file that VTK reads, ``state.h5`` holds strictly increasing times
without a zero row, ``diagnostics.csv`` parses and its times are a prefix of the other files'
(it is written last, frame by frame), the ``.vtkhdf`` files hold whole steps at those times,
and ``checkpoint.h5`` loads and belongs to a frame the csv holds.
"""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import h5py
import numpy as np
import pytest
from conftest import REQUIRED

from filvtk.output.checkpoint import load_checkpoint
from filvtk.output.diagnostics import read_diagnostics_csv
from filvtk.output.vtp import read_pvd

#: files that hold a run's results (the .png is redrawn on a clock, it is not compared)
COMPARED = ("diagnostics.csv", "centerline.pvd", "tube.pvd")


def temp_files(folder: Path) -> list[Path]:
    """Temporary files of atomic writes left anywhere under ``folder``."""
    return [p for p in folder.rglob(".*.tmp")]


def _vtp_reads(path: Path) -> bool:
    from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return reader.GetOutput().GetNumberOfPoints() > 0


def increasing(values: list[float]) -> bool:
    """Strictly increasing: no duplicate, no frame out of order."""
    return bool(np.all(np.diff(values) > 0))


def consistent(folder: Path) -> list[float]:
    """Assert that ``folder`` is consistent (module docstring); return the csv's times."""
    assert not temp_files(folder), temp_files(folder)
    csv = read_diagnostics_csv(folder / "diagnostics.csv")["time"].tolist()
    assert increasing(csv), csv
    for series in ("centerline", "tube"):
        pvd = folder / f"{series}.pvd"
        if pvd.exists():
            entries = read_pvd(pvd)
            times = [t for t, _ in entries]
            assert times[:len(csv)] == csv and increasing(times)
            for _, file in entries:
                assert _vtp_reads(folder / file), file
    if (folder / "state.h5").exists():
        with h5py.File(folder / "state.h5", "r", locking=False) as h5:
            times = h5["time"][()].tolist()
            assert times[:len(csv)] == csv and increasing(times)
            assert all(np.abs(x).max() > 0 for x in h5["X"][()]), "a zero row"
    for series in ("centerline", "tube"):
        if (folder / f"{series}.vtkhdf").exists():
            with h5py.File(folder / f"{series}.vtkhdf", "r", locking=False) as h5:
                times = h5["VTKHDF/Steps/Values"][()].tolist()
                assert times[:len(csv)] == csv and increasing(times)
                assert len(h5["VTKHDF/NumberOfPoints"]) == len(times)
    if (folder / "checkpoint.h5").exists():
        state, frame_time = load_checkpoint(folder / "checkpoint.h5")
        assert state["frames"] <= len(csv) and csv[state["frames"] - 1] == frame_time
    return csv


def same_run(a: Path, b: Path) -> None:
    """Assert that two output folders hold the same run, bit for bit."""
    for name in COMPARED:
        if (a / name).exists() or (b / name).exists():
            assert (a / name).read_bytes() == (b / name).read_bytes(), name
    for series in ("centerline", "tube"):
        if (a / series).is_dir():
            names = sorted(p.name for p in (a / series).iterdir())
            assert names == sorted(p.name for p in (b / series).iterdir()), series
            for name in names:
                assert (a / series / name).read_bytes() == (b / series / name).read_bytes()
    for name in ("state.h5", "centerline.vtkhdf", "tube.vtkhdf"):
        if (a / name).exists() or (b / name).exists():
            assert h5_datasets(a / name).keys() == h5_datasets(b / name).keys(), name
            for key, value in h5_datasets(a / name).items():
                assert np.array_equal(value, h5_datasets(b / name)[key]), f"{name}: {key}"


def h5_datasets(path: Path) -> dict[str, np.ndarray]:
    """Every dataset of an HDF5 file by its path."""
    out = {}
    with h5py.File(path, "r") as h5:
        h5.visititems(lambda name, obj: out.__setitem__(name, obj[()])
                      if isinstance(obj, h5py.Dataset) else None)
    return out


class SmallDisk:
    """A tmpfs of a given size mounted on a folder (root only), resized with :meth:`resize`."""

    def __init__(self, path: Path, size: str):
        self.path = path
        path.mkdir(parents=True, exist_ok=True)
        why = None
        if os.geteuid() != 0:
            why = "needs root (mount -t tmpfs)"
        elif not shutil.which("mount"):
            why = "needs the mount command"
        else:
            done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs",
                                   str(path)], capture_output=True, text=True)
            if done.returncode:
                why = f"cannot mount a tmpfs: {done.stderr.strip()}"
        if why:
            if REQUIRED:
                pytest.fail(f"FILVTK_REQUIRE_INTEGRATION=1 but the full-disk test {why}")
            pytest.skip(f"the full-disk test {why}; run the tests as root (CI does)")

    def resize(self, size: str) -> None:
        subprocess.run(["mount", "-o", f"remount,size={size}", str(self.path)], check=True)

    def unmount(self) -> None:
        subprocess.run(["umount", "-l", str(self.path)], check=False)
