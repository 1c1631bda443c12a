"""Output of explicit runs (explicit/output.py): frames readable as they are
written, even from a process killed mid-run."""
import subprocess
import sys
import textwrap

import meshio
import numpy as np
import pytest
import skfem

from skfem_meshfree.explicit.output import OutputWriter, cell_averages, frame_safe

WRITER = textwrap.dedent("""
    import sys, time
    import numpy as np, skfem
    from skfem_meshfree.explicit.output import OutputWriter
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))
    w = OutputWriter(sys.argv[1], m)
    for k in range(3):
        w.write(0.1 * k, {"displacement": np.full((m.nvertices, 2), float(k))},
                {"von_mises": np.full(m.nelements, float(k))})
    print("written", flush=True)
    time.sleep(120)  # killed here, the writer never closed
""")


def _mesh():
    return skfem.MeshQuad.init_tensor(np.linspace(0, 1, 5), np.linspace(0, 1, 5))


@pytest.mark.parametrize("suffix", [".xdmf", ".pvd"])
def test_a_killed_run_keeps_its_frames(tmp_path, suffix):
    """A process killed (SIGKILL) after three frames, its writer never closed:
    the file opens in meshio with the three frames (XDMF: the index is
    rewritten after every frame)."""
    out = tmp_path / f"run{suffix}"
    p = subprocess.Popen([sys.executable, "-c", WRITER, str(out)], stdout=subprocess.PIPE,
                         text=True, cwd=tmp_path)
    try:
        assert p.stdout.readline().strip() == "written"
    finally:
        p.kill()
        p.wait()
    if suffix == ".xdmf":
        with meshio.xdmf.TimeSeriesReader(str(out)) as rd:
            rd.read_points_cells()
            assert rd.num_steps == 3
            t, pd, cd = rd.read_data(2)
        assert t == pytest.approx(0.2) and pd["displacement"].shape == (25, 3)
        assert np.all(pd["displacement"][:, :2] == 2.0) and np.all(cd["von_mises"][0] == 2.0)
    else:
        frames = sorted(tmp_path.glob("run_*.vtu"))
        assert len(frames) == 3 and out.read_text().count("<DataSet") == 3
        assert np.all(meshio.read(frames[-1]).point_data["displacement"][:, :2] == 2.0)
    assert not list(tmp_path.glob("*.tmp"))  # the index replaced atomically


def test_xdmf_index_before_close(tmp_path, monkeypatch):
    """Before close, after each frame, the XDMF file on disk lists every frame."""
    monkeypatch.chdir(tmp_path)
    m = _mesh()
    w = OutputWriter(tmp_path / "run.xdmf", m)
    for k in range(2):
        w.write(float(k), {"displacement": np.zeros((m.nvertices, 2))}, {})
        with meshio.xdmf.TimeSeriesReader(str(tmp_path / "run.xdmf")) as rd:
            rd.read_points_cells()
            assert rd.num_steps == k + 1
    w.close()
    w.close()  # safe twice
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "run.xdmf")) as rd:
        rd.read_points_cells()
        assert rd.num_steps == 2


def test_bad_suffix_and_cell_averages():
    with pytest.raises(ValueError, match=r"\.xdmf"):
        OutputWriter("run.vtk", _mesh())
    from skfem_meshfree.explicit import LinearElastic, Model
    m = _mesh()
    md = Model([skfem.Basis(m, skfem.ElementVector(skfem.ElementQuad1()), intorder=3)],
               material=LinearElastic(1.0, 0.3), density=1.0)
    md.zone_forces[0].vm[:] = 2.0
    cd = cell_averages(m, md.zone_forces)
    assert np.allclose(cd["von_mises"], 2.0) and np.all(cd["plastic_strain"] == 0.0)


def test_frame_safe_never_masks_the_error(caplog):
    def broken():
        raise OSError("disk full")
    frame_safe(broken)
    assert "could not write the last frame" in caplog.text


def test_frames_mark_the_zones_and_the_particles(tmp_path, monkeypatch):
    """Every frame carries ``zone`` (per element, the basis index) and
    ``particle`` (per node) beside the fields ParaView warps and colours by."""
    from skfem_meshfree import MeshfreeBasis
    from skfem_meshfree.explicit import LinearElastic, Model
    monkeypatch.chdir(tmp_path)
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 2, 5), np.linspace(0, 1, 3))
    m = m.with_subdomains({"fe": lambda x: x[0] < 1, "mf": lambda x: x[0] > 1})
    e = skfem.ElementVector(skfem.ElementQuad1())
    fe = skfem.Basis(m, e, elements="fe", intorder=3)
    mf = MeshfreeBasis(m, e, elements="mf", order=1, support=2.0, boundary="interface")
    md = Model([fe, mf], material=LinearElastic(1.0, 0.3), density=1.0)
    md.run(0.05, dt=0.01, output=str(tmp_path / "z.xdmf"), progress=False)
    with meshio.xdmf.TimeSeriesReader(str(tmp_path / "z.xdmf")) as rd:
        rd.read_points_cells()
        _, pd, cd = rd.read_data(rd.num_steps - 1)
    zone = cd["zone"][0]
    assert np.array_equal(zone[m.subdomains["fe"]], np.zeros(len(m.subdomains["fe"])))
    assert np.array_equal(zone[m.subdomains["mf"]], np.ones(len(m.subdomains["mf"])))
    assert np.array_equal(np.flatnonzero(pd["particle"]), np.sort(mf.particles))
    assert len(mf.particles) > 0 and set(pd) == {"displacement", "velocity", "particle"}


@pytest.mark.parametrize("fmt", ["HDF", "XML"])
def test_xdmf_series_in_another_folder_reads_back(tmp_path, monkeypatch, fmt):
    """``output="<folder>/run.xdmf"`` run from elsewhere: the series reads back
    from any working folder, its HDF5 data beside the index (``<name>.h5``),
    nothing left in the working folder; inline XML without h5py."""
    if fmt == "HDF":
        pytest.importorskip("h5py", reason='the HDF5 path needs h5py (pip install ".[hdf5]")')
    else:
        monkeypatch.setitem(sys.modules, "h5py", None)  # as if not installed
    work, out = tmp_path / "work", tmp_path / "results"
    work.mkdir()
    out.mkdir()
    monkeypatch.chdir(work)
    m = _mesh()
    w = OutputWriter(out / "run.xdmf", m)
    for k in range(2):
        w.write(float(k), {"displacement": np.full((m.nvertices, 2), float(k))}, {})
    w.close()
    assert list(work.iterdir()) == []
    assert (out / "run.h5").exists() == (fmt == "HDF")
    monkeypatch.chdir(tmp_path)
    with meshio.xdmf.TimeSeriesReader(str(out / "run.xdmf")) as rd:
        rd.read_points_cells()
        assert rd.num_steps == 2
        _, pd, _ = rd.read_data(1)
    assert np.all(pd["displacement"][:, :2] == 1.0)
