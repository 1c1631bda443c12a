"""``python -m skfem_meshfree``: command-line tools.

``python -m skfem_meshfree warmup`` compiles the numba kernels a first model uses
(each kernel is compiled once, on its first call, and cached on disk), so that the
first real run does not pay for it.  Its stages, each a tiny model:

- ``static2d``: coupled Q1 / meshfree bases on quads, scalar (Poisson) and vector
  (elasticity, directional supports), assembled, a functional of the solution;
- ``static3d``: the same on hexahedra;
- ``explicit2d``: a few explicit steps of a coupled 2D J2 block pressed by a rigid
  plane with friction (``method="segment"`` contact);
- ``explicit3d``: the same in 3D.

The kernels go to numba's cache folder (printed; ``NUMBA_CACHE_DIR`` chooses it), so
the warmup is worth running once per installation, Python and numba version and CPU.
"""
import argparse
import sys
import time

from . import MeshfreeBasis
from ._cache import _probe
from .explicit import J2Plasticity, Model, RigidPlane

STAGES = {}


def _stage(fn):
    STAGES[fn.__name__.removeprefix("_")] = fn
    return fn


def _static(mesh, element, vector_element):
    import numpy as np
    import skfem
    from skfem.models.elasticity import linear_elasticity
    from skfem.models.poisson import laplace, unit_load


    mesh = mesh.with_subdomains({"fe": lambda x: x[0] < 0.5, "mf": lambda x: x[0] >= 0.5})
    x = np.full((mesh.dim(), 1), 0.5)
    x[0] = 0.75  # a point of the meshfree zone
    fe = skfem.Basis(mesh, element, elements="fe")
    mf = MeshfreeBasis(mesh, element, elements="mf", order=1, support=2.0)
    K = skfem.asm(laplace, [fe, mf])
    f = skfem.asm(unit_load, [fe, mf])
    d = skfem.solve(*skfem.condense(K, f, D=fe.get_dofs()))
    mf.nodal_values(d)
    mf.evaluate(x)

    @skfem.Functional
    def square(w):
        return w["uh"] ** 2

    square.assemble(mf, uh=mf.interpolate(d))
    fe = skfem.Basis(mesh, vector_element, elements="fe")
    mf = MeshfreeBasis(mesh, vector_element, elements="mf", order=1, support=2.0,
                       support_shape="directional")
    K = skfem.asm(linear_elasticity(1.0, 1.0), [fe, mf])
    u = np.zeros(K.shape[0])
    mf.nodal_values(u)
    mf.evaluate(x)


@_stage
def _static2d():
    import numpy as np
    import skfem
    g = np.linspace(0, 1, 6)
    _static(skfem.MeshQuad.init_tensor(g, g), skfem.ElementQuad1(),
            skfem.ElementVector(skfem.ElementQuad1()))


@_stage
def _static3d():
    import numpy as np
    import skfem
    g = np.linspace(0, 1, 4)
    _static(skfem.MeshHex.init_tensor(g, g, g), skfem.ElementHex1(),
            skfem.ElementVector(skfem.ElementHex1()))


def _explicit(mesh, element, steps=5):
    """A coupled J2 block (meshfree for x < 0.5), fixed at its bottom, pressed at its
    top by a rigid plane with friction: ``steps`` explicit steps (the plane touches
    the top at the first one)."""
    import numpy as np
    import skfem


    dim = mesh.dim()
    mesh = mesh.with_subdomains({"fe": lambda x: x[0] >= 0.5, "mf": lambda x: x[0] < 0.5})
    fe = skfem.Basis(mesh, element, elements="fe", intorder=3)
    mf = MeshfreeBasis(mesh, element, elements="mf", support=2.0)
    md = Model([fe, mf], J2Plasticity(E=200e3, nu=0.3, yield_stress=250.0), density=7.8e-9)
    md.fix(fe.get_dofs(lambda x: x[-1] == 0.0).all(), displacement=0.0)
    top = np.nonzero(np.isclose(mesh.p[-1], 1.0))[0]
    down = -np.eye(dim)[-1]
    # 2D: the facet-integrated contact (numba); 3D: nodal penalty springs
    md.add_contact(RigidPlane(np.eye(dim)[-1] * (1 + 1e-7), down, velocity=1e3 * down),
                   top, friction=0.1, method="segment" if dim == 2 else "penalty")
    dt = 0.9 * md.stable_time_step()
    md.run(steps * dt, dt=dt, progress=False)


@_stage
def _explicit2d():
    import numpy as np
    import skfem
    g = np.linspace(0, 1, 5)
    _explicit(skfem.MeshQuad.init_tensor(g, g), skfem.ElementVector(skfem.ElementQuad1()))


@_stage
def _explicit3d():
    import numpy as np
    import skfem
    g = np.linspace(0, 1, 4)
    _explicit(skfem.MeshHex.init_tensor(g, g, g), skfem.ElementVector(skfem.ElementHex1()))


def _dispatchers():
    """The package's numba dispatchers loaded so far."""
    from numba.core.dispatcher import Dispatcher
    found = {}
    for name, mod in list(sys.modules.items()):
        if mod is None or not name.startswith("skfem_meshfree"):
            continue
        for obj in list(vars(mod).values()):
            if isinstance(obj, Dispatcher):
                found[id(obj)] = obj
    return list(found.values())


def _counts():
    """(specializations compiled, specializations loaded from the cache) so far, of the
    dispatchers at module level (kernels built at run time are not counted)."""
    compiled = loaded = 0
    for d in _dispatchers():
        stats = d.stats
        compiled += sum(stats.cache_misses.values())
        loaded += sum(stats.cache_hits.values())
    return compiled, loaded


def cache_dir():
    """The folder numba caches the package's kernels in (None if it cannot)."""
    from numba.core.caching import FunctionCache

    try:
        return FunctionCache(_probe)._cache_path
    except (RuntimeError, AttributeError):
        return None


def warmup(stages=None, quiet=False, out=None):
    """Run the warmup ``stages`` (default all); returns {stage: (seconds, compiled,
    loaded)}: wall time and specializations compiled / loaded from the cache."""
    from tqdm.auto import tqdm

    out = sys.stdout if out is None else out
    stages = list(STAGES) if stages is None else list(stages)
    if not quiet:
        print(f"numba cache: {cache_dir()}", file=out)
    done = {}
    t_all = time.perf_counter()
    bar = tqdm(stages, desc="warmup", unit="stage", disable=quiet, file=out,
               bar_format="{desc}: {n_fmt}/{total_fmt} stages |{bar}| {elapsed}")
    for name in bar:
        bar.set_description_str(f"warmup {name}")
        c0, l0 = _counts()
        t0 = time.perf_counter()
        STAGES[name]()
        dt = time.perf_counter() - t0
        c1, l1 = _counts()
        done[name] = (dt, c1 - c0, l1 - l0)
        if not quiet:
            bar.write(f"{name:11s} {dt:6.1f} s: {c1 - c0} kernel specializations compiled, "
                      f"{l1 - l0} loaded from the cache", file=out)
    bar.set_description_str("warmup")
    bar.close()
    if not quiet:
        total = time.perf_counter() - t_all
        print(f"warmup done in {total:.1f} s; later runs load the kernels from the cache.",
              file=out)
    return done


def main(argv=None):
    ap = argparse.ArgumentParser(
        prog="python -m skfem_meshfree",
        description="skfem-meshfree command-line tools.",
        epilog="warmup: compile (and cache) the numba kernels a first model uses, so "
               "that the first real run does not pay for it (several minutes of CPU on "
               "an empty cache; seconds once cached).")
    sub = ap.add_subparsers(dest="command", metavar="COMMAND")
    w = sub.add_parser(
        "warmup", help="compile and cache the numba kernels a first model uses",
        description=__doc__.split("\n\n", 1)[1].strip(),
        formatter_class=argparse.RawDescriptionHelpFormatter)
    w.add_argument("--only", nargs="+", choices=list(STAGES), metavar="STAGE",
                   help=f"run only these stages (of {', '.join(STAGES)})")
    w.add_argument("--quiet", action="store_true", help="print nothing")
    args = ap.parse_args(argv)
    if args.command is None:
        ap.print_help()
        return 0
    warmup(args.only, quiet=args.quiet)
    return 0


if __name__ == "__main__":
    sys.exit(main())
