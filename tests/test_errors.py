"""Bad input gets a clear error naming what is wrong and what would work."""
import numpy as np
import pytest
import skfem

from skfem_meshfree import InconsistentMomentError, MeshfreeBasis

from .helpers import make_mesh


def test_unsupported_mesh():
    m = skfem.MeshTri2.init_circle(1)
    with pytest.raises(ValueError, match="MeshTri1/ElementTriP1"):
        MeshfreeBasis(m, skfem.ElementTriP2())


def test_unsupported_element_on_supported_mesh():
    m = make_mesh("tri", 4)
    with pytest.raises(ValueError, match="takes ElementTriP1"):
        MeshfreeBasis(m, skfem.ElementTriP2())
    with pytest.raises(ValueError, match="ElementVector"):
        MeshfreeBasis(m, skfem.ElementVector(skfem.ElementTriP2()))


@pytest.mark.parametrize("kw, match", [
    ({"order": 3}, "order"),
    ({"support": -1.0}, "positive"),
    ({"support": float("nan")}, "positive"),
    ({"kernel": "gaussian"}, "cubic"),
    ({"boundary": "dirichlet"}, "interface"),
    ({"integration": "monte-carlo"}, "gauss"),
])
def test_bad_parameters(kw, match):
    with pytest.raises(ValueError, match=match):
        MeshfreeBasis(make_mesh("quad", 4), skfem.ElementQuad1(), **kw)


@pytest.mark.parametrize("scheme", ["scni", "lbi"])
def test_intorder_only_for_gauss(scheme):
    with pytest.raises(ValueError, match="gauss"):
        MeshfreeBasis(make_mesh("quad", 4), skfem.ElementQuad1(), integration=scheme,
                      intorder=4)


def test_support_too_small_for_the_order_names_a_working_support():
    m = make_mesh("quad", 6)
    with pytest.raises(InconsistentMomentError) as err:
        MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=1.0, kernel="cubic-sphere")
    msg = str(err.value)
    assert "x = [" in msg and "element" in msg and "particle(s)" in msg
    assert "support >=" in msg
    c = float(msg.split("support >= ")[1].split()[0])
    assert c > 1.0
    MeshfreeBasis(m, skfem.ElementQuad1(), order=1, support=1.05 * c, kernel="cubic-sphere")


def test_point_outside_the_zone():
    m = make_mesh("quad", 6).with_subdomains({"mf": lambda x: x[0] > 0.5})
    mf = MeshfreeBasis(m, skfem.ElementQuad1(), elements="mf")
    with pytest.raises(ValueError, match="outside the meshfree zone"):
        mf.probes(np.array([[0.2], [0.5]]))
    with pytest.raises(ValueError, match="element of the meshfree zone"):
        mf.evaluate(np.array([[0.2], [0.5]]), cells=[0])
