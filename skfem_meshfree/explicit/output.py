"""Output of explicit runs with meshio, written as the run goes.

- ``*.xdmf``: an XDMF time series (meshio's ``TimeSeriesWriter``; HDF5 data
  with h5py installed, inline XML otherwise).  The XDMF index is written when
  the writer closes, which the solver does on success and on every failure.
- ``*.pvd``: one VTU file per frame plus a ParaView collection rewritten
  after every frame, so the frames written stay readable even if the process
  is killed.

Point data: the nodal displacement and velocity (padded to 3 components, so
ParaView's "Warp By Vector" shows the deformed mesh).  Cell data: per
background element, the averages over its integration points of the
effective plastic strain and the von Mises stress.
"""
import logging
from pathlib import Path

import meshio
import numpy as np
from skfem.io.meshio import to_meshio

logger = logging.getLogger(__name__)


def _pad3(a):
    a = np.asarray(a)
    if a.shape[1] == 3:
        return a
    return np.hstack([a, np.zeros((a.shape[0], 3 - a.shape[1]))])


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
            self._w.__enter__()
            self._w.write_points_cells(self.points, self.cells)
        elif self.path.suffix == ".pvd":
            self._w = None
        else:
            raise ValueError(f"output={str(path)!r}: use a file name ending in .xdmf "
                             "(XDMF time series) or .pvd (VTU files + ParaView collection).")

    def write(self, t, point_data, cell_data):
        """One frame: ``point_data`` name -> (nnodes, k), ``cell_data`` name ->
        (nelements,)."""
        pd = {k: (_pad3(v) if v.ndim == 2 else v) for k, v in point_data.items()}
        cd = {k: [v] for k, v in cell_data.items()}
        if self._w is not None:
            self._w.write_data(float(t), point_data=pd, cell_data=cd)
        else:
            name = f"{self.path.stem}_{self.frames:05d}.vtu"
            meshio.Mesh(self.points, self.cells, point_data=pd, cell_data=cd).write(
                str(self.path.with_name(name)))
            self._pvd.append((float(t), name))
            body = "\n".join(f'    <DataSet timestep="{tt!r}" file="{f}"/>'
                             for tt, f in self._pvd)
            self.path.write_text(
                '<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1">\n'
                f"  <Collection>\n{body}\n  </Collection>\n</VTKFile>\n")
        self.frames += 1

    def close(self):
        """Finish the file (the XDMF index); safe to call twice."""
        if self._w is not None:
            self._w.__exit__(None, None, None)
            self._w = None
            logger.info("wrote %d frames to %s", self.frames, self.path)
