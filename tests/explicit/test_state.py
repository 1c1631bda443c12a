"""The state and the energy account (explicit/state.py)."""
import numpy as np

from skfem_meshfree.explicit.state import EnergyAccount, State


def test_energy_balance_over_the_running_largest():
    e = EnergyAccount()
    assert e.balance(2.0) == (0.0, 2.0)  # the first sample books E_0
    e.internal, e.external = 1.0, -0.5
    bal, scale = e.balance(0.5)
    assert e.initial == 2.0 and scale == 2.0 and bal == abs(0.5 + 1.0 + 0.5 - 2.0) / 2.0
    e.internal = 10.0
    assert e.balance(0.0)[1] == 10.0 and e.balance(0.0)[1] == 10.0


def test_state_defaults():
    s = State(0.0, np.zeros((2, 1)), np.zeros((2, 1)))
    assert s.steps == 0 and s.f_int.size == 0
