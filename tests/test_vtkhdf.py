"""The VTKHDF series (format "vtkhdf", filvtk/output/vtkhdf.py) read back with VTK's own
``vtkHDFReader``, step by step: the same meshes as the ``.vtp`` series, no ``.vtp`` series
when it is the only format, a resumed run cut and continued, arrays that appear late."""

from __future__ import annotations

import numpy as np
import pytest
from test_output import SCENE, TIMES, make_frame, write_run
from vtkmodules.util.numpy_support import vtk_to_numpy
from vtkmodules.vtkIOHDF import vtkHDFReader
from vtkmodules.vtkIOXML import vtkXMLPolyDataReader

from filvtk.errors import SceneError
from filvtk.output import OutputWriter
from filvtk.output.vtkhdf import VERSION
from filvtk.output.vtp import read_pvd


def read_steps(path) -> list[dict]:
    """Every step of a VTKHDF file: time, points, cells, point and field arrays."""
    reader = vtkHDFReader()
    reader.SetFileName(str(path))
    reader.UpdateInformation()
    info = reader.GetOutputInformation(0)
    times = info.Get(reader.GetExecutive().TIME_STEPS())
    steps = []
    for i in range(reader.GetNumberOfSteps()):
        reader.SetStep(i)
        reader.Update()
        steps.append({"time": times[i], **arrays(reader.GetOutput())})
    return steps


def arrays(poly) -> dict:
    def attributes(data):
        return {data.GetArrayName(i): vtk_to_numpy(data.GetArray(i))
                for i in range(data.GetNumberOfArrays())}

    return {"points": vtk_to_numpy(poly.GetPoints().GetData()),
            "lines": vtk_to_numpy(poly.GetLines().GetConnectivityArray()),
            "line_offsets": vtk_to_numpy(poly.GetLines().GetOffsetsArray()),
            "strips": vtk_to_numpy(poly.GetStrips().GetConnectivityArray()),
            "point_data": attributes(poly.GetPointData()),
            "field_data": attributes(poly.GetFieldData()),
            "scalars": poly.GetPointData().GetScalars().GetName()}


def read_vtp(path) -> dict:
    reader = vtkXMLPolyDataReader()
    reader.SetFileName(str(path))
    reader.Update()
    return arrays(reader.GetOutput())


def test_vtkhdf_alone_writes_no_vtp_series_and_reads_back_per_step(tmp_path):
    frames = write_run(tmp_path, formats=("vtkhdf",))
    names = {p.name for p in tmp_path.iterdir()}
    assert {"centerline.vtkhdf", "tube.vtkhdf"} <= names
    assert not names & {"centerline", "tube", "centerline.pvd", "tube.pvd", "state.h5"}
    steps = read_steps(tmp_path / "centerline.vtkhdf")
    assert [s["time"] for s in steps] == TIMES                  # exactly: stored as float64
    for step, frame in zip(steps, frames, strict=True):
        n = len(frame.filaments[0]["X"])
        assert np.array_equal(step["points"], np.concatenate([f["X"] for f in frame.filaments]))
        assert np.array_equal(step["point_data"]["kappa1"][:n], frame.filaments[0]["kappa1"])
        assert np.array_equal(step["point_data"]["velocity"][n:], frame.filaments[1]["velocity"])
        assert np.array_equal(step["field_data"]["length"], frame.diagnostics["length"])
        assert step["field_data"]["TimeValue"].tolist() == [frame.time]
        assert step["scalars"] == "curvature"
    tube = read_steps(tmp_path / "tube.vtkhdf")
    assert len(tube) == len(TIMES) and len(tube[0]["strips"]) > 0


def test_vtkhdf_steps_equal_the_vtp_files(tmp_path):
    """With both formats, every step of each VTKHDF file is its frame's .vtp file."""
    write_run(tmp_path, formats=("pvd", "vtkhdf"))
    for kind in ("centerline", "tube"):
        steps = read_steps(tmp_path / f"{kind}.vtkhdf")
        files = read_pvd(tmp_path / f"{kind}.pvd")
        assert [s["time"] for s in steps] == [t for t, _ in files]
        for step, (_, file) in zip(steps, files, strict=True):
            vtp = read_vtp(tmp_path / file)
            for key in ("points", "lines", "line_offsets", "strips"):
                assert np.array_equal(step[key], vtp[key]), (kind, key)
            assert step["field_data"].pop("Time").tolist() == [step["time"]]   # the reader's
            for group in ("point_data", "field_data"):
                assert sorted(step[group]) == sorted(vtp[group])
                for name, values in vtp[group].items():
                    assert np.array_equal(step[group][name], values, equal_nan=True), name
        size = (tmp_path / f"{kind}.vtkhdf").stat().st_size
        vtp_size = sum(p.stat().st_size for p in (tmp_path / kind).iterdir())
        assert size < 1.5 * vtp_size, (kind, size, vtp_size)


def test_a_resumed_run_cuts_the_later_steps_and_appends(tmp_path):
    write_run(tmp_path, formats=("vtkhdf",))
    later = [make_frame(t, with_helix=True) for t in (0.125, 0.175)]
    with OutputWriter(tmp_path, SCENE, formats=("vtkhdf",), resume_time=0.1) as out:
        for frame in later:
            out.write(frame)
    steps = read_steps(tmp_path / "centerline.vtkhdf")
    assert [s["time"] for s in steps] == [0.0, 0.05, 0.1, 0.125, 0.175]
    assert np.array_equal(steps[3]["points"][:len(later[0].filaments[0]["X"])],
                          later[0].filaments[0]["X"])
    assert np.array_equal(steps[2]["points"], read_steps(tmp_path / "centerline.vtkhdf")[2]
                          ["points"])


def test_a_resume_without_the_file_is_refused_naming_it(tmp_path):
    """A new file would hold only the steps after the resume time (it used to be made)."""
    write_run(tmp_path, formats=("vtkhdf",))
    (tmp_path / "tube.vtkhdf").unlink()
    with pytest.raises(SceneError, match="it is missing; the checkpoint needs its first 3 "
                                         "steps") as info:
        OutputWriter(tmp_path, SCENE, formats=("vtkhdf",), resume_time=0.1, resume_frames=3)
    assert info.value.file == str(tmp_path / "tube.vtkhdf")
    assert not (tmp_path / "tube.vtkhdf").exists()


def test_an_array_that_appears_late_is_nan_before(tmp_path):
    """contact_force from the third frame on, a diagnostic ``link`` too: NaN before."""
    frames = [make_frame(t, contact=i >= 2) for i, t in enumerate(TIMES)]
    for frame in frames[2:]:
        frame.diagnostics["link"] = 2.0
    with OutputWriter(tmp_path, SCENE, formats=("vtkhdf",)) as out:
        for frame in frames:
            out.write(frame)
    steps = read_steps(tmp_path / "centerline.vtkhdf")
    assert np.isnan(steps[1]["point_data"]["contact_force"]).all()
    n = len(frames[3].filaments[0]["X"])
    assert np.array_equal(steps[3]["point_data"]["contact_force"][:n],
                          frames[3].filaments[0]["contact_force"])
    assert np.isnan(steps[0]["field_data"]["link"]).all()
    assert steps[4]["field_data"]["link"].tolist() == [2.0]


def test_the_file_says_vtkhdf_2_0_polydata(tmp_path):
    import h5py

    write_run(tmp_path, formats=("vtkhdf",), times=TIMES[:2])
    with h5py.File(tmp_path / "tube.vtkhdf") as f:
        assert tuple(f["VTKHDF"].attrs["Version"]) == VERSION == (2, 0)
        assert f["VTKHDF"].attrs["Type"] == b"PolyData"
        assert f["VTKHDF/Steps"].attrs["NSteps"] == 2


@pytest.mark.parametrize("formats", [("h5",), ("pvd",)])
def test_other_formats_remove_a_stale_vtkhdf(tmp_path, formats):
    write_run(tmp_path, formats=("vtkhdf",))
    write_run(tmp_path, formats=formats)
    assert not (tmp_path / "centerline.vtkhdf").exists()


def test_the_superblock_checksum_is_lookup3_and_holds_for_a_file_hdf5_wrote(tmp_path):
    """The published test values of Jenkins' hashlittle, and the checksum HDF5 itself wrote
    into a fresh file's superblock (version 3): what clear_write_flag recomputes."""
    from filvtk.output.vtkhdf import _lookup3

    assert _lookup3(b"") == 0xDEADBEEF
    assert _lookup3(b"Four score and seven years ago") == 0x17770551
    write_run(tmp_path, formats=("vtkhdf",))
    head = (tmp_path / "centerline.vtkhdf").read_bytes()[:48]
    assert head[8] == 3 and head[9] == 8 and head[11] == 0          # v3, 8-byte addresses
    assert _lookup3(head[:44]) == int.from_bytes(head[44:], "little")
