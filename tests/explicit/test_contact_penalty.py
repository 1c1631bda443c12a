"""Nodal penalty springs with Coulomb friction (explicit/contact/penalty.py):
upsetting, stick and slip, Hertz."""
import numpy as np
import pytest

from .contact_cases import (
    check_frictionless_upsetting,
    check_hertz,
    check_slab_method,
    check_stick_then_slip,
    hertz,
)


@pytest.mark.parametrize("model", ["fe", "mf"])
def test_frictionless_upsetting_platen_pressure(model):
    """Nodal springs: platen pressure 2k within 1% (measured 1.0004-1.0006)."""
    check_frictionless_upsetting(model, "penalty")


@pytest.mark.slow
def test_upsetting_with_friction_follows_the_slab_method():
    """Measured: mu = 0.1: 1.113 against 1.119; mu = 0.2: 1.217 against 1.257
    (the FE block sticks near the axis, so it rises a little less)."""
    check_slab_method("penalty")


def test_stick_then_slip_at_mu_n():
    """Nodal springs: slip at mu N within 2% (measured: to 1e-4)."""
    check_stick_then_slip("penalty")


@pytest.mark.slow
def test_hertz_cylinder_on_half_plane():
    """Hertz with nodal springs: the springs' forces k max(-g, 0) are the
    pressure's samples, and they sum to the tool's force."""
    m, b, md, ct, top, r, P, E, nu, R = hertz("penalty")
    x = m.p[:, top].T + r.u[b.nodal_dofs[:, top].T]
    g, _ = ct.tool.gap(x)
    f = ct.k * np.maximum(-g, 0.0)
    check_hertz(x, f, P, E, nu, R)
    assert abs(f.sum() * 2 / P - 1) < 0.01
    assert r.energy["kinetic"][-1] < 0.01 * r.energy["internal"][-1]
