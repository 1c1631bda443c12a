"""The one place where the explicit API's inputs are checked.

Each argument of :class:`~.model.Model`, ``fix``, ``add_force``,
``add_contact``, the tools and ``run`` is declared with its valid values,
as FEBio's or LS-DYNA's keyword checks do: a real number in a range
(:class:`Range`), an integer (:class:`Integer`), one of a few words
(:class:`Choice`), a flag (:class:`Flag`), ``None`` or one of those
(:class:`Maybe`); arrays by shape and finiteness (:func:`real_array`,
:func:`nodal_array`); DOFs (:func:`dof_indices`); functions of time by the
shape and finiteness of what they return, at every call
(:class:`TimeFunction`).  A bad value is refused where it enters, with
:class:`~skfem_meshfree.errors.InputTypeError` (not a number, floats for
DOFs, a list for a dict, ...) or :class:`~skfem_meshfree.errors.InputValueError`
(out of range, wrong shape, NaN, ...): the message names the argument, what
it got and what would work.  A function of time that goes wrong during a run
stops it with a :class:`~.errors.SimulationError` naming the input.  The
arguments of ``Model`` and ``add_contact`` and the zones' meshes are checked
with these by :mod:`.model_checks`.
"""
import math
import numbers
import os
import reprlib
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from ..errors import InputTypeError, InputValueError
from .errors import SimulationError

__all__ = ["Range", "Integer", "Choice", "Flag", "Maybe", "TimeFunction", "RUN", "show",
           "real_array", "finite", "nodal_array", "dof_indices", "indices",
           "check_run_arguments", "check_record", "check_output"]

_repr = reprlib.Repr()
_repr.maxstring, _repr.maxother, _repr.maxlist = 40, 60, 6


def show(value):
    """A short repr of a user's value for a message (arrays by their shape
    beyond a few entries, numpy scalars as numbers)."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, np.ndarray) and value.size > 6:
        return f"array of shape {value.shape} ({value.dtype})"
    if isinstance(value, np.ndarray):
        return repr(value)
    return _repr.repr(value)


def _is_real(value):
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


class Range:
    """The valid values of one real parameter: finite (``inf=True``: or
    ``+inf``), ``> gt``, ``>= ge``, ``< lt``, ``<= le`` (each bound optional),
    with the parameter's ``meaning`` and an optional ``note`` for the error
    message."""

    def __init__(self, meaning, gt=None, ge=None, lt=None, note="", le=None, inf=False):
        self.meaning, self.gt, self.ge, self.lt, self.note = meaning, gt, ge, lt, note
        self.le, self.inf = le, inf

    def holds(self, v):
        """Whether the float ``v`` is a valid value."""
        return ((math.isfinite(v) or (self.inf and v == math.inf))
                and (self.gt is None or v > self.gt) and (self.ge is None or v >= self.ge)
                and (self.lt is None or v < self.lt) and (self.le is None or v <= self.le))

    def describe(self):
        """The valid values in words: "a positive number", "in (-1, 0.5)", ...."""
        hi = self.lt if self.lt is not None else self.le
        if self.gt == 0 and hi is None:
            return "a positive number"
        if self.gt is not None and hi is not None:
            return f"in ({self.gt:g}, {hi:g}{')' if self.lt is not None else ']'}"
        if self.ge is not None and hi is not None:
            return f"in [{self.ge:g}, {hi:g}{')' if self.lt is not None else ']'}"
        if self.ge is not None:
            return f"a number >= {self.ge:g}"
        if self.gt is not None:
            return f"a number > {self.gt:g}"
        if hi is not None:
            return f"a number {'<' if self.lt is not None else '<='} {hi:g}"
        return "a finite number"

    def check(self, name, value):
        """``value`` as a float; ``InputTypeError`` (a ``TypeError``) unless it
        is a real number (not a string, ``None``, a bool or an array),
        ``InputValueError`` (a ``ValueError``) outside the range.  Both
        messages name the argument, its value and what would work."""
        if not _is_real(value):
            raise InputTypeError(f"{name}={show(value)}: {self.meaning} must be a real number "
                                 f"({self.describe()}), not {type(value).__name__}.")
        v = float(value)
        if not self.holds(v):
            note = f" ({self.note})" if self.note else ""
            raise InputValueError(f"{name}={show(value)}: {self.meaning} must be "
                                  f"{self.describe()}{note}.")
        return v


class Integer:
    """An integer ``>= ge`` (not a float, not a bool)."""

    def __init__(self, meaning, ge=1):
        self.meaning, self.ge = meaning, ge

    def describe(self):
        return "a positive integer" if self.ge == 1 else f"an integer >= {self.ge}"

    def check(self, name, value):
        if not isinstance(value, numbers.Integral) or isinstance(value, (bool, np.bool_)):
            raise InputTypeError(f"{name}={show(value)}: {self.meaning} must be "
                                 f"{self.describe()}, not {type(value).__name__}.")
        if value < self.ge:
            raise InputValueError(f"{name}={value!r}: {self.meaning} must be "
                                  f"{self.describe()}.")
        return int(value)


class Choice:
    """One of the strings ``options``."""

    def __init__(self, meaning, options):
        self.meaning, self.options = meaning, tuple(options)

    def describe(self):
        return "one of " + ", ".join(repr(o) for o in self.options)

    def check(self, name, value):
        if not (isinstance(value, str) and value in self.options):
            raise InputValueError(f"{name}={show(value)}: {self.meaning}; use "
                                  f"{self.describe()}.")
        return value


class Flag:
    """``True`` or ``False``."""

    def __init__(self, meaning):
        self.meaning = meaning

    def describe(self):
        return "True or False"

    def check(self, name, value):
        if not isinstance(value, (bool, np.bool_)):
            raise InputTypeError(f"{name}={show(value)}: {self.meaning}; use True or False, "
                                 f"not {type(value).__name__}.")
        return bool(value)


class Maybe:
    """``None`` (meaning ``none``) or a value of the declaration ``decl``."""

    def __init__(self, decl, none):
        self.decl, self.none = decl, none

    def describe(self):
        return f"None ({self.none}) or {self.decl.describe()}"

    def check(self, name, value):
        if value is None:
            return None
        try:
            return self.decl.check(name, value)
        except (InputTypeError, InputValueError) as err:
            raise type(err)(f"{err} Or None: {self.none}.") from None


# -- arrays, DOFs ------------------------------------------------------------------

def real_array(name, value):
    """``value`` as a float64 array; ``InputTypeError`` unless it holds real
    numbers (strings, None, booleans, complex or objects are refused)."""
    a = np.asarray(value) if not isinstance(value, np.ndarray) else value
    if a.dtype.kind not in "iuf":
        raise InputTypeError(f"{name}={show(value)}: real numbers wanted, got "
                             f"{type(value).__name__} ({a.dtype}).")
    return np.asarray(a, dtype=np.float64)


def finite(name, a, where=None):
    """``a`` if every entry is finite; else ``InputValueError`` naming the first
    bad entry (``where(k)``: words for flat index k, e.g. its DOF)."""
    ok = np.isfinite(a)
    if not ok.all():
        k = int(np.flatnonzero(~ok.ravel())[0])
        at = where(k) if where is not None else (f"entry {k}" if a.ndim else "")
        at = f" at {at}" if at else ""
        raise InputValueError(f"{name}: {a.ravel()[k]}{at} ({int((~ok).sum())} "
                              "non-finite value(s)); give finite numbers.")
    return a


def nodal_array(name, value, dofs):
    """A field of the model's DOFs as ``(nnodes, dim)`` (a copy): a vector of
    length N in scikit-fem's numbering, or an array ``(dim, nnodes)`` (as
    ``u[basis.nodal_dofs]``) or ``(nnodes, dim)``; finite."""
    a = real_array(name, value)
    dim, nnodes = dofs.shape
    N = dim * nnodes
    if a.shape == (N,):
        out = a[dofs.T]
    elif a.shape == (dim, nnodes):
        out = a.T.copy()
    elif a.shape == (nnodes, dim):
        out = a.copy()
    else:
        raise InputValueError(
            f"{name}: expected a vector of length N = {N} (scikit-fem's DOF numbering), or "
            f"an array ({dim}, {nnodes}) (component, node: as u[basis.nodal_dofs]) or "
            f"({nnodes}, {dim}) (node, component); got shape {a.shape}.")
    return finite(name, out, lambda k: f"DOF {dofs[k % dim, k // dim]} (node {k // dim}, "
                                       f"component {k % dim})")


def dof_indices(name, dofs, N):
    """Global DOFs (int64, in the order given, repeats kept) of an index array,
    a list, a scikit-fem ``DofsView`` or a boolean mask of length N."""
    return indices(name, dofs, N, "DOF")


def indices(name, x, n, what="DOF"):
    """Indices (int64, in the order given, repeats kept) into ``n`` things
    (``what``: "DOF", "node"): an index array, a list, a scikit-fem
    ``DofsView`` (DOFs) or a boolean mask of length n; refused: names,
    floats, masks of another length, an empty selection, out of range."""
    if isinstance(x, (str, bytes)):
        hint = (f"basis.get_dofs({x!r}).all() (a named boundary of the mesh) or "
                "basis.get_dofs(lambda x: x[0] == 0.0).all()" if what == "DOF" else
                f"mesh.facets[:, mesh.boundaries[{x!r}]] flattened, or "
                "np.nonzero(condition on mesh.p)[0]")
        raise InputTypeError(f"{name}={x!r} is a name, not {what}s: give {what} indices, e.g. "
                             f"{hint}.")
    if hasattr(x, "all") and not isinstance(x, np.ndarray):
        x = x.all()  # a scikit-fem DofsView
    a = np.asarray(x)
    if a.dtype == bool:
        if a.shape != (n,):
            hint = "; for a mask over the nodes use basis.nodal_dofs[:, mask]" \
                if what == "DOF" else ""
            raise InputValueError(f"{name}: a boolean mask needs one entry per {what} ({n}), "
                                  f"got shape {a.shape}{hint}.")
        a = np.flatnonzero(a)
    elif a.dtype.kind not in "iu" and not (a.size == 0 and a.dtype.kind == "f"):
        raise InputTypeError(f"{name}={show(x)}: {what} indices must be integers, got "
                             f"{a.dtype}; give an integer array or a boolean mask.")
    a = a.astype(np.int64).ravel()
    if a.size == 0:
        raise InputValueError(f"{name} selects no {what} (an empty selection: check its "
                              "condition, e.g. np.isclose(x[0], 0.0) instead of x[0] == 0.0).")
    bad = (a < 0) | (a >= n)
    if bad.any():
        raise InputValueError(f"{name}: {what} {a[bad][0]} is out of range ({int(bad.sum())} "
                              f"such index(es)); the model's {what}s are 0 .. {n - 1}.")
    return a


class TimeFunction:
    """A user's function of time ``f(t)``, its value checked at every call:
    one of ``shapes`` (``wants``: them in words) and finite.  At set-up
    (:meth:`validate`) a bad value is an ``InputValueError``; during a run
    (a call) a :class:`~.errors.SimulationError` naming the input ``name``."""

    def __init__(self, name, f, shapes, wants):
        if not callable(f):
            raise InputTypeError(f"{name}={show(f)} is not a function of time t; give one, "
                                 "e.g. lambda t: 1.0 + 0.0 * t.")
        self.name, self.f, self.shapes, self.wants = name, f, tuple(shapes), wants

    def _value(self, t, fail):
        v = self.f(t)
        if type(v) is np.ndarray and v.dtype == np.float64 and v.shape in self.shapes:
            if v.size <= 4:  # a tool's velocity, one number: cheaper than a ufunc
                if all(map(math.isfinite, v.flat)):
                    return v
            elif np.isfinite(v).all():
                return v
        try:
            a = np.asarray(v)
        except (TypeError, ValueError):  # ragged
            a = np.asarray(None)
        if a.dtype.kind not in "iuf":
            fail(f"{self.name} returned {show(v)} at t = {t:.6g}: not numbers; it must return "
                 f"{self.wants}.")
        a = np.asarray(a, dtype=np.float64)
        if a.shape not in self.shapes:
            fail(f"{self.name} returned shape {a.shape} at t = {t:.6g} ({show(v)}); it must "
                 f"return {self.wants}.")
        if not np.isfinite(a).all():
            fail(f"{self.name} returned a non-finite value at t = {t:.6g} ({show(v)}); it "
                 f"must return {self.wants}, finite.")
        return a

    def __call__(self, t):
        def fail(msg):
            raise SimulationError(msg, time=t)
        return self._value(t, fail)

    def validate(self, t):
        """The value at t, checked at set-up."""
        def fail(msg):
            raise InputValueError(msg)
        return self._value(t, fail)


# -- run ---------------------------------------------------------------------------

#: Declarations of the arguments of :meth:`Model.run` (``t_end``, ``record``,
#: ``output`` and ``progress`` are checked apart).
RUN = {
    "dt": Maybe(Range("the time step", gt=0.0), "safety times the stable step"),
    "safety": Range("the factor on the stable step", gt=0.0, le=1.0),
    "unsafe_dt": Flag("unsafe_dt says whether a dt above the stable step is accepted"),
    "reestimate_every": Integer("the most steps between stable-step estimates"),
    "reestimate_strain": Maybe(Range("the fall of the predicted stable step that makes a new "
                                     "estimate", gt=0.0, inf=True),
                               "no prediction between estimates"),
    "dt_min": Maybe(Range("the smallest stable step, as a fraction of the first", gt=0.0,
                          lt=1.0, note="e.g. 0.01"), "no limit"),
    "record_every": Integer("the steps between samples"),
    "output_every": Maybe(Integer("the steps between frames"), "about 50 frames"),
    "energy_tolerance": Maybe(Range("the largest energy balance error", gt=0.0, inf=True,
                                    note="e.g. 0.1"), "no check"),
    "max_steps": Maybe(Integer("the most steps of the run"), "no limit"),
    "fold_check": Choice("the check of folded elements", ("error", "warn", "off")),
    "fold_check_every": Maybe(Integer("the steps between fold checks"), "every 20 steps"),
    "progress": Flag("progress says whether a tqdm progress bar is shown"),
}
_APART = {"self", "t_end", "record", "output", "observers"}


def check_run_arguments(model, args):
    """Check the arguments ``args`` of :meth:`Model.run` (its ``locals()``:
    every one must be declared in :data:`RUN` or checked here); returns the
    ``record`` dict with each entry's DOFs as an int64 array in the order
    asked for (the columns of :attr:`Result.displacement` keep it)."""
    undeclared = set(args) - set(RUN) - _APART
    if undeclared:
        raise TypeError(f"Model.run arguments {sorted(undeclared)} are not declared in "
                        "skfem_meshfree/explicit/inputs.py (RUN).")
    t_end = Range("the end time").check("t_end", args["t_end"])
    if not t_end > model.t:
        raise InputValueError(f"t_end={show(args['t_end'])} must be later than the model's time "
                              f"{model.t:.6g} (a run goes on from the model's time).")
    for k, decl in RUN.items():
        decl.check(k, args[k])
    check_output(args["output"])
    return check_record(args["record"], model.N)


def check_record(record, N):
    """``record``: ``None`` or a dict name -> DOFs (:func:`dof_indices`, order kept)."""
    if record is None:
        return None
    if not isinstance(record, Mapping):
        raise InputTypeError(f"record={show(record)}: give a dict name -> DOFs, e.g. "
                             "record={'tip': dofs}, not a " f"{type(record).__name__}.")
    return {k: dof_indices(f"record[{k!r}]", v, N) for k, v in record.items()}


def check_output(output):
    """``output``: ``None`` or a ``*.xdmf`` / ``*.pvd`` path in a folder that exists."""
    if output is None:
        return
    if not isinstance(output, (str, os.PathLike)):
        raise InputTypeError(f"output={show(output)}: give a file name (str or Path) ending "
                             "in .xdmf or .pvd, or None.")
    path = Path(output)
    if path.suffix not in (".xdmf", ".pvd"):
        raise InputValueError(f"output={str(output)!r}: use a file name ending in .xdmf "
                              "(XDMF time series) or .pvd (VTU files + ParaView collection).")
    if not path.parent.is_dir():
        raise InputValueError(f"output={str(output)!r}: the folder {str(path.parent)!r} does "
                              "not exist; create it first.")
