"""Thread counts and pools: one parser for the package's two environment
variables, one pool policy.

- ``SKFEM_MESHFREE_THREADS``: threads of the basis blocks and of the static
  assembly (default: numba's thread count).
- ``SKFEM_MESHFREE_FORCE_THREADS``: threads of the explicit internal force
  (default 1: opt-in; the states are the same to the last bit with any
  number).

A ``threads=`` argument, where a function takes one, overrides both.
"""
import os
from concurrent.futures import ThreadPoolExecutor, wait

import numba

__all__ = ["env_threads", "default_threads", "force_threads", "force_pool", "results"]

_POOLS = {}
# a forked child has none of the parent's threads: it makes its own pools
os.register_at_fork(after_in_child=_POOLS.clear)


def env_threads(name, default):
    """A positive thread count from the environment variable ``name``, or
    ``default`` where it is unset or empty."""
    env = os.environ.get(name)
    if not env:
        return default
    try:
        n = int(env)
    except ValueError:
        n = 0
    if n < 1:
        raise ValueError(f"{name}={env!r}; use a positive integer.")
    return n


def default_threads():
    """Threads for the blocks and the assembly: ``SKFEM_MESHFREE_THREADS`` if
    set, else numba's thread count (``NUMBA_NUM_THREADS``, by default the
    number of cores)."""
    return env_threads("SKFEM_MESHFREE_THREADS", None) or int(numba.get_num_threads())


def force_threads():
    """Threads of the explicit internal force: ``SKFEM_MESHFREE_FORCE_THREADS``,
    default 1 (the threads' hand-offs cost about what a step's share saves on
    small machines; see the performance notes in ``docs/``)."""
    return env_threads("SKFEM_MESHFREE_FORCE_THREADS", 1)


def force_pool(n=None):
    """The pool of ``n`` threads of the internal force (default
    :func:`force_threads`), made once per count and process."""
    n = force_threads() if n is None else int(n)
    pool = _POOLS.get(n)
    if pool is None:
        pool = _POOLS[n] = ThreadPoolExecutor(max_workers=n,
                                              thread_name_prefix="skfem_meshfree-force")
    return pool


def results(futures):
    """The futures' results in order; on an error (or Ctrl-C) every one is
    waited for before it is raised, so no kernel still writes shared arrays."""
    try:
        return [fu.result() for fu in futures]
    except BaseException:
        wait(futures)
        raise
