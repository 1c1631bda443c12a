"""Output of explicit runs with meshio, written as the run goes.

- ``*.xdmf``: an XDMF time series (meshio's ``TimeSeriesWriter``; HDF5 data
  in ``<name>.h5`` beside the index with h5py installed, inline XML
  otherwise).  After every frame the HDF5
  data is flushed and the XDMF index rewritten (to a temporary file, then
  renamed over the old one), so the frames written stay readable even if the
  process is killed.
- ``*.pvd``: one VTU file per frame plus a ParaView collection rewritten
  after every frame, with the same guarantee.

Point data: the nodal displacement and velocity (padded to 3 components, so
ParaView's "Warp By Vector" shows the deformed mesh), and ``particle`` (1 at
a meshfree zone's particles, 0 at FE-type nodes).  Cell data: per
background element, the averages over its integration points of the
effective plastic strain and the von Mises stress, and ``zone`` (the index
of the basis the element belongs to in the model's list, -1 for none).
"""
import logging
import os
from pathlib import Path

import meshio
import numpy as np
from skfem.io.meshio import to_meshio

from .errors import SimulationError

logger = logging.getLogger(__name__)

__all__ = ["OutputWriter", "FrameWriter", "cell_averages", "zone_fields", "frame_safe"]


def _pad3(a):
    a = np.asarray(a)
    if a.shape[1] == 3:
        return a
    return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])


def _replace_text(path, write):
    """``write(tmp)`` then rename ``tmp`` over ``path`` (atomic on POSIX; the
    temporary name is the process's own, so two writers of one path never
    rename each other's file)."""
    tmp = path.with_name(f"{path.name}.{os.getpid()}.tmp")
    write(tmp)
    os.replace(tmp, path)


class OutputWriter:
    """Writes frames of a run to ``path`` (``.xdmf`` or ``.pvd``)."""

    def __init__(self, path, mesh):
        self.path = Path(path)
        m = to_meshio(mesh)
        self.points = _pad3(m.points)
        self.cells = m.cells
        self.frames = 0
        self._pvd = []
        if self.path.suffix == ".xdmf":
            try:
                import h5py  # noqa: F401
                fmt = "HDF"
            except ImportError:
                fmt = "XML"
            self._w = meshio.xdmf.TimeSeriesWriter(str(self.path), data_format=fmt)
            if fmt == "HDF":  # beside the index, where readers look for it (meshio's
                import h5py  # own __enter__ puts it in the working folder)
                self._w.h5_filename = str(self.path.with_suffix(".h5"))
                self._w.h5_file = h5py.File(self._w.h5_filename, "w")
            else:
                self._w.__enter__()
            self._w.write_points_cells(self.points, self.cells)
            self._write_index()
        elif self.path.suffix == ".pvd":
            self._w = None
        else:
            raise ValueError(f"output={str(path)!r}: use a file name ending in .xdmf "
                             "(XDMF time series) or .pvd (VTU files + ParaView collection).")

    def _write_index(self):
        """The XDMF index of the frames so far, on disk, with its data flushed."""
        h5 = getattr(self._w, "h5_file", None)
        if h5 is not None:
            h5.flush()
        _replace_text(self.path, lambda tmp: meshio._common.write_xml(tmp, self._w.xdmf_file))

    def write(self, t, point_data, cell_data):
        """One frame: ``point_data`` name -> (nnodes, k), ``cell_data`` name ->
        (nelements,)."""
        pd = {k: (_pad3(v) if v.ndim == 2 else v) for k, v in point_data.items()}
        cd = {k: [v] for k, v in cell_data.items()}
        if self._w is not None:
            self._w.write_data(float(t), point_data=pd, cell_data=cd)
            self._write_index()
        else:
            name = f"{self.path.stem}_{self.frames:05d}.vtu"
            meshio.Mesh(self.points, self.cells, point_data=pd, cell_data=cd).write(
                str(self.path.with_name(name)))
            self._pvd.append((float(t), name))
            body = "\n".join(f'    <DataSet timestep="{tt!r}" file="{f}"/>'
                             for tt, f in self._pvd)
            _replace_text(self.path, lambda tmp: tmp.write_text(
                '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{body}\n  </Collection>\n</VTKFile>\n"))
        self.frames += 1

    def close(self):
        """Finish the file (the XDMF index, the HDF5 file); safe to call twice."""
        if self._w is not None:
            self._w.__exit__(None, None, None)
            self._w = None
            logger.info("wrote %d frames to %s", self.frames, self.path)


def cell_averages(mesh, zone_forces):
    """Per mesh element, the averages over its integration points of the
    effective plastic strain and the von Mises stress of ``zone_forces``."""
    ne = mesh.nelements
    vol = np.zeros(ne)
    ep = np.zeros(ne)
    vm = np.zeros(ne)
    for zf in zone_forces:
        tb = zf.table
        vol += np.bincount(tb.cell, weights=tb.dx, minlength=ne)
        ep += np.bincount(tb.cell, weights=tb.dx * zf.hist[:, 6], minlength=ne)
        vm += np.bincount(tb.cell, weights=tb.dx * zf.vm, minlength=ne)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"plastic_strain": np.where(vol > 0, ep / vol, 0.0),
                "von_mises": np.where(vol > 0, vm / vol, 0.0)}


def zone_fields(mesh, zone_forces):
    """Per mesh element the index of its zone (-1: none), per node 1.0 at the
    meshfree zones' particles (0 elsewhere): constant fields of the output."""
    zone = np.full(mesh.nelements, -1.0)
    particle = np.zeros(mesh.nvertices)
    for zf in zone_forces:
        zone[np.unique(zf.table.cell)] = zf.index
        particle[np.asarray(getattr(zf.basis, "particles", []), dtype=np.int64)] = 1.0
    return zone, particle


def frame_safe(frame):
    """Write a last frame if possible (never masks the original error)."""
    try:
        frame()
    except Exception:  # noqa: BLE001
        logger.warning("could not write the last frame after a failure", exc_info=True)


class FrameWriter:
    """The output of a run as an observer (:mod:`.record`): a frame every
    ``every`` steps, at the start and at the end; on a
    :class:`~.errors.SimulationError` a last frame; the file closed however
    the run ends.  ``nodal(d)``: nodal values of coefficients."""

    needs_velocity = True

    def __init__(self, path, mesh, every, nodal, zone_forces):
        self.writer = OutputWriter(path, mesh)
        self.every, self.mesh, self.nodal, self.zone_forces = every, mesh, nodal, zone_forces
        self.zone, self.particle = zone_fields(mesh, zone_forces)

    def frame(self, state):
        """Write ``state`` as a frame."""
        cd = cell_averages(self.mesh, self.zone_forces)
        cd["zone"] = self.zone
        self.writer.write(state.t, {"displacement": self.nodal(state.d),
                                    "velocity": self.nodal(state.v),
                                    "particle": self.particle}, cd)

    def on_start(self, state):
        self.frame(state)

    def on_sample(self, state):
        self.frame(state)

    def on_failure(self, state, error):
        if isinstance(error, SimulationError):
            frame_safe(lambda: self.frame(state))
        self.writer.close()

    def on_end(self, state):
        self.writer.close()
