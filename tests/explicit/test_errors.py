"""The explicit solver's failures (explicit/errors.py)."""
import pytest

from skfem_meshfree.errors import MeshfreeError
from skfem_meshfree.explicit.errors import (
    InvertedElementError,
    SimulationError,
    StableStepCollapseError,
)


@pytest.mark.parametrize("cls", [SimulationError, InvertedElementError,
                                 StableStepCollapseError])
def test_bases_and_attributes(cls):
    err = cls("stopped", time=1.5)
    assert isinstance(err, MeshfreeError) and isinstance(err, RuntimeError)
    assert err.time == 1.5 and err.result is None and str(err) == "stopped"
    with pytest.raises(MeshfreeError):
        raise err


def test_the_failure_names_where():
    e = InvertedElementError("x", zone=1, cell=7, point=3, x=[0.5, 0.5])
    assert (e.zone, e.cell, e.point) == (1, 7, 3)
    c = StableStepCollapseError("y", step=0.1, first=1.0, zone=0, cell=2)
    assert (c.step, c.first, c.zone, c.cell) == (0.1, 1.0, 0, 2)
