"""Material parameters: declared next to their ranges (materials/base.py).

Each parameter is checked by its declaration (Range): a value outside the
range is a ValueError naming the argument, the value and the valid values; a
string, None, a bool or an array is a TypeError saying a real number is wanted.
"""
import numpy as np
import pytest

from skfem_meshfree.explicit import (
    J2Plasticity,
    LinearElastic,
    Material,
    NeoHookean,
    StVenantKirchhoff,
)
from skfem_meshfree.explicit.materials import Range


@pytest.mark.parametrize("kw, match", [
    (dict(E=-1, nu=0.3), r"E=-1: Young's modulus must be a positive number\."),
    (dict(E=0.0, nu=0.3), r"E=0.0: Young's modulus must be a positive number"),
    (dict(E=np.inf, nu=0.3), r"E=inf: Young's modulus must be a positive number"),
    (dict(E=np.nan, nu=0.3), r"E=nan: Young's modulus"),
    (dict(E=1, nu=0.5), r"nu=0.5: Poisson's ratio must be in \(-1, 0.5\)\."),
    (dict(E=1, nu=-1.0), r"nu=-1.0: Poisson's ratio must be in \(-1, 0.5\)"),
])
@pytest.mark.parametrize("cls", [LinearElastic, StVenantKirchhoff, NeoHookean])
def test_elastic_constants_out_of_range(cls, kw, match):
    with pytest.raises(ValueError, match=match):
        cls(**kw)


@pytest.mark.parametrize("kw, match", [
    (dict(yield_stress=0.0), r"yield_stress=0.0: the initial yield stress must be a "
                             r"positive number\."),
    (dict(yield_stress=-5), r"yield_stress=-5: the initial yield stress"),
    (dict(yield_stress=1.0, hardening=-1.0),
     r"hardening=-1.0: the hardening modulus must be a number >= 0 \(linear isotropic "
     r"hardening modulus; 0 is perfect plasticity\)\."),
    (dict(yield_stress=1.0, hardening=np.inf), r"hardening=inf"),
])
def test_j2_parameters_out_of_range(kw, match):
    with pytest.raises(ValueError, match=match):
        J2Plasticity(E=1.0, nu=0.3, **kw)


@pytest.mark.parametrize("value", ["200e3", None, True, np.array([1.0]), np.array(1.0),
                                   [1.0], 1 + 2j])
def test_non_numbers_are_refused(value):
    with pytest.raises(TypeError, match=r"E=.*: Young's modulus must be a real number "
                                        r"\(a positive number\), not "):
        LinearElastic(E=value, nu=0.3)
    with pytest.raises(TypeError, match=r"yield_stress=.*must be a real number"):
        J2Plasticity(E=1.0, nu=0.3, yield_stress=value)


def test_real_numbers_of_any_type_are_accepted():
    m = J2Plasticity(E=np.float32(2.0), nu=np.float64(0.25), yield_stress=np.int64(3),
                     hardening=0)
    assert (m.E, m.nu, m.yield_stress, m.hardening) == (2.0, 0.25, 3.0, 0.0)
    assert all(type(x) is float for x in (m.E, m.nu, m.yield_stress, m.hardening))
    assert repr(m) == "J2Plasticity(E=2, nu=0.25, yield_stress=3, hardening=0)"
    assert repr(NeoHookean(1e3, 0.3)) == "NeoHookean(E=1000, nu=0.3)"


def test_the_derived_constants():
    m = LinearElastic(E=2.6, nu=0.3)
    assert abs(m.mu - 1.0) < 1e-15 and abs(m.lam - 1.5) < 1e-14
    assert abs(m.bulk - (1.5 + 2 / 3)) < 1e-14
    assert m.wave_modulus(2) == m.lam + 2 * m.mu
    assert np.array_equal(m.params(), [m.lam, m.mu, m.bulk, np.inf, 0.0])
    j = J2Plasticity(2.6, 0.3, 4.0, 5.0)
    assert np.array_equal(j.params(), [j.lam, j.mu, j.bulk, 4.0, 5.0])
    assert j.plastic and not m.plastic


def test_range_in_words():
    assert Range("x", gt=0.0).describe() == "a positive number"
    assert Range("x", ge=0.0).describe() == "a number >= 0"
    assert Range("x", gt=-1.0, lt=0.5).describe() == "in (-1, 0.5)"
    assert Range("x", gt=2.0).describe() == "a number > 2"
    assert Range("x", lt=2.0).describe() == "a number < 2"
    assert Range("x").describe() == "a finite number"
    assert Range("x", gt=0.0).check("x", 3) == 3.0


def test_a_user_law_declares_its_own_parameters():
    class Spring(Material):
        PARAMETERS = {"k": Range("the stiffness", gt=0.0)}

        def __init__(self, k):
            (self.k,) = self.checked(k=k)
            super().__init__(E=self.k, nu=0.0)

    assert Spring(2).k == 2.0 and Spring(2).E == 2.0 and repr(Spring(2)) == "Spring(k=2)"
    with pytest.raises(ValueError, match=r"k=-1: the stiffness must be a positive number"):
        Spring(-1)
    with pytest.raises(TypeError, match="Spring declares no parameter 'c'"):
        Spring.checked(c=1.0)
