"""Rigid tools: signed distances, normals, motion, and the check of a tool's
gap (explicit/contact/tools.py)."""
import numpy as np
import pytest

from skfem_meshfree.explicit import (
    RigidCircle,
    RigidCylinder,
    RigidPlane,
    RigidPolyline,
    RigidSphere,
)
from skfem_meshfree.explicit.contact import RigidTool
from skfem_meshfree.explicit.contact.tools import checked_gap


def test_tools_gap_and_motion():
    """Signed distances and normals of every tool, and their motion."""
    x = np.array([[0.0, 2.0], [3.0, 0.5]])
    g, n = RigidPlane([0, 1], [0, 1]).gap(x)
    assert np.allclose(g, [1.0, -0.5]) and np.allclose(n, [[0, 1], [0, 1]])
    c = RigidCircle([0, 0], 1.0, velocity=[1.0, 0.0])
    g, n = c.gap(np.array([[2.0, 0.0]]))
    assert np.isclose(g[0], 1.0) and np.allclose(n, [[1, 0]])
    c.advance(0.5)
    assert np.allclose(c.position(), [0.5, 0.0])
    g, _ = RigidSphere([0, 0, 0], 1.0).gap(np.array([[0.0, 0.0, 0.5]]))
    assert np.isclose(g[0], -0.5)
    g, n = RigidCylinder([0, 0, 0], [0, 0, 1], 1.0).gap(np.array([[0.0, 3.0, 7.0]]))
    assert np.isclose(g[0], 2.0) and np.allclose(n, [[0, 1, 0]])
    # a flat punch with rounded corners, the tool above the line
    p = RigidPolyline([[-1.0, 1.0], [-1.0, 0.0], [1.0, 0.0], [1.0, 1.0]], fillet=0.2)
    g, n = p.gap(np.array([[0.0, -0.1], [-1.0 - 0.1 / np.sqrt(2), -0.1 / np.sqrt(2)]]))
    assert np.isclose(g[0], 0.1) and np.allclose(n[0], [0, -1])
    # next to the corner the distance is to the fillet arc of radius 0.2 about (-0.8, 0.2)
    d = np.hypot(-1.0 - 0.1 / np.sqrt(2) + 0.8, -0.1 / np.sqrt(2) - 0.2) - 0.2
    assert np.isclose(g[1], d)
    with pytest.raises(ValueError):
        RigidCircle([0, 0, 0], 1.0)
    with pytest.raises(ValueError):
        RigidPlane([0, 0], [0, 0])


def test_tool_moves_by_the_midpoint_rule_and_never_back():
    """advance(t) integrates the velocity by the midpoint rule; an earlier t
    leaves the tool where it is."""
    c = RigidCircle([0, 0], 1.0, velocity=lambda t: np.array([t, 0.0]))
    c.advance(2.0)
    assert np.allclose(c.offset, [2.0, 0.0])  # v(1) * 2
    c.advance(1.0)
    assert np.allclose(c.offset, [2.0, 0.0])
    assert np.allclose(c.position(), [2.0, 0.0])


class _BadTool(RigidTool):
    dim = 2

    def __init__(self):
        super().__init__()
        self.reference = np.zeros(2)

    def gap(self, x):
        return np.zeros(len(x) + 1), np.zeros_like(x)


def test_checked_gap_refuses_wrong_shapes():
    """A user tool whose gap returns the wrong shapes is refused by name."""
    x = np.zeros((3, 2))
    g, n = checked_gap(RigidPlane([0, 0], [0, 1]), x)
    assert g.dtype == n.dtype == np.float64 and g.flags.c_contiguous
    with pytest.raises(ValueError, match="_BadTool.gap returned shapes"):
        checked_gap(_BadTool(), x)
