"""The explicit time loop by hand: ``CentralDifference`` step by step, against ``Model.run``.

A coupled block (FE for x < 0.5, meshfree beyond; J2 plasticity, F-bar),
fixed at the bottom, with an initial shearing velocity and a rigid plane
pressed into its top (penalty contact), is advanced 100 steps of a fixed
``dt`` twice: once by ``Model.run(100 * dt, dt=dt)`` and once by driving
:class:`skfem_meshfree.explicit.integrator.CentralDifference` by hand, with
the run's rule for the last step (shortened to end at ``t_end``).  The two
give the same displacements, velocities, plastic history and energies to
the last bit: the run is this loop plus its step control and observers.

Run ``python examples/step_loop.py`` (``--steps``, default 100: a few
seconds); it prints the differences and writes no files.
"""
import argparse

import numpy as np
import skfem

from skfem_meshfree import MeshfreeBasis
from skfem_meshfree.explicit import J2Plasticity, Model, RigidPlane
from skfem_meshfree.explicit.integrator import CentralDifference


def build():
    """The block: 8 x 4 quads on [0, 1] x [0, 0.5], FE | meshfree at x = 0.5."""
    m = skfem.MeshQuad.init_tensor(np.linspace(0, 1, 9), np.linspace(0, 0.5, 5))
    m = m.with_subdomains({"fe": lambda x: x[0] < 0.5, "mf": lambda x: x[0] >= 0.5})
    e = skfem.ElementVector(skfem.ElementQuad1())
    bases = [skfem.Basis(m, e, elements="fe", intorder=3),
             MeshfreeBasis(m, e, elements="mf", order=1, support=2.0)]
    model = Model(bases, material=J2Plasticity(E=1e3, nu=0.3, yield_stress=2.0),
                  density=1.0)
    b = bases[0]
    model.fix(b.get_dofs(lambda x: x[1] == 0.0).all(), displacement=0.0)
    v = np.zeros(model.N)
    v[b.nodal_dofs[0]] = 0.2 * m.p[1]
    model.set_initial_velocity(v)
    top = np.nonzero(np.isclose(m.p[1], 0.5))[0]
    model.add_contact(RigidPlane([0.0, 0.5], [0.0, -1.0], velocity=[0.0, -0.5]), top,
                      friction=0.2)
    return model


def by_hand(model, dt, steps):
    """``steps`` steps of ``dt`` by hand, as ``Model.run(model.t + steps * dt, dt=dt)``
    takes them: the last one ends exactly at t_end."""
    t_end = model.t + steps * dt
    stepper = CentralDifference(model.zone_forces, model.mass, model.fixed, model.prescribed,
                                model.loads, model.contacts, model.energy)
    state = model.state

    def next_step(t):
        rem = t_end - t
        return rem if 0.0 < rem < 1.5 * dt else dt
    dt_now = next_step(state.t)
    stepper.start(state, dt_now, dt)
    while state.t < t_end - 1e-12 * dt:
        stepper.advance(state, dt_now)
        dt_next = next_step(state.t)
        stepper.finish(state, dt_now, dt_next, dt)  # contacts over the step in use
        dt_now = dt_next
    return state


def main(steps=100):
    """Both loops; returns the largest differences (all zero) and the plastic strain."""
    run_model, hand_model = build(), build()
    dt = 0.5 * run_model.stable_time_step()
    r = run_model.run(run_model.t + steps * dt, dt=dt, progress=False)
    state = by_hand(hand_model, dt, steps)
    diff = {
        "steps": (r.steps, state.steps),
        "displacement": float(np.abs(run_model.d - state.d).max()),
        "velocity": float(np.abs(run_model.vel - state.v).max()),
        "history": max(float(np.abs(a - b).max())
                       for a, b in zip(run_model.hist, hand_model.hist)),
        "internal energy": abs(run_model.energy.internal - hand_model.energy.internal),
        "contact work": abs(run_model.energy.contact - hand_model.energy.contact),
        "max effective plastic strain": float(max(h[:, 6].max() for h in hand_model.hist)),
        "contact force on the tool": run_model.contacts[0].force_on_tool.tolist(),
    }
    for k, v in diff.items():
        print(f"{k:30s} {v}")
    return diff, run_model, hand_model


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100)
    main(ap.parse_args().steps)
