"""Sorted-array and CSR helpers shared by the search, the layouts, the
assembly and the explicit solver (the bottom of the package: imports nothing
of it)."""
import numba
import numpy as np

__all__ = ["counting_sort", "csr_from_keys", "pairs_csr", "scatter_max", "scatter_min",
           "lower_bound", "sort_run", "row_ranges", "max_row_length"]


@numba.njit(cache=True, nogil=True)
def counting_sort(key, by_id, nkeys):
    """The CSR pointer of ``key`` (values below ``nkeys``) and the order of its
    entries by key, then by ``by_id`` (the entries in ascending id): a stable
    counting sort, what ``np.lexsort((ids, key))`` gives in O(n)."""
    ptr = np.zeros(nkeys + 1, dtype=np.int64)
    for i in range(len(key)):
        ptr[key[i] + 1] += 1
    for k in range(nkeys):
        ptr[k + 1] += ptr[k]
    fill = ptr[:-1].copy()
    order = np.empty(len(key), dtype=np.int64)
    for j in range(len(by_id)):
        i = by_id[j]
        order[fill[key[i]]] = i
        fill[key[i]] += 1
    return ptr, order


def csr_from_keys(keys, nrows, npart):
    """CSR by row of the pairs ``row * npart + particle``, particles ascending."""
    key = np.sort(np.concatenate(keys)) if keys else np.zeros(0, dtype=np.int64)
    row, part = np.divmod(key, npart)
    ptr = np.zeros(nrows + 1, dtype=np.int64)
    np.cumsum(np.bincount(row, minlength=nrows), out=ptr[1:])
    return ptr, part


@numba.njit(cache=True, inline="always")
def lower_bound(a, lo, hi, v):
    """The first index in ``a[lo:hi]`` (ascending) whose entry is not below
    ``v`` (``hi`` if none), by bisection."""
    while lo < hi:
        mid = (lo + hi) // 2
        if a[mid] < v:
            lo = mid + 1
        else:
            hi = mid
    return lo


@numba.njit(cache=True, inline="always")
def sort_run(a, lo, hi):
    """Sort ``a[lo:hi]`` in place: insertion sort for the short runs of a CSR
    row (a few dozen entries), quicksort beyond 32."""
    if hi - lo > 32:
        a[lo:hi].sort()
        return
    for i in range(lo + 1, hi):
        v = a[i]
        j = i
        while j > lo and a[j - 1] > v:
            a[j] = a[j - 1]
            j -= 1
        a[j] = v


@numba.njit(cache=True, nogil=True)
def pairs_csr(rows, parts, n, nrows):
    """CSR by row of the pairs ``(rows[k], parts[k])``, ``k < n``, particles
    ascending per row (what :func:`csr_from_keys` gives)."""
    ptr, order = counting_sort(rows[:n], np.arange(n), nrows)
    out = parts[order]
    for i in range(nrows):
        sort_run(out, ptr[i], ptr[i + 1])
    return ptr, out


@numba.njit(cache=True, nogil=True)
def _scatter_extreme(out, idx, val, largest):
    """``np.maximum.at`` (``largest``) or ``np.minimum.at`` in one pass, NaN
    propagating as there; checks the indices first."""
    o = out.reshape(out.shape[0], -1)
    v = val.reshape(val.shape[0], -1)
    n = o.shape[0]
    for i in range(len(idx)):
        if idx[i] >= n or idx[i] < -n:
            raise IndexError("scatter_max / scatter_min: an index is out of range")
    for i in range(len(idx)):
        for k in range(o.shape[1]):
            x = v[i, k]
            if (x > o[idx[i], k] if largest else x < o[idx[i], k]) or x != x:
                o[idx[i], k] = x


def scatter_max(out, idx, val):
    """``np.maximum.at(out, idx, val)`` in one pass (NaN propagates as there):
    ``out`` (n,) with ``val`` (m,), or ``out`` (n, k) with ``val`` (m, k), both
    C-contiguous floats; an index outside [-n, n) raises IndexError."""
    _scatter_extreme(out, idx, val, True)


def scatter_min(out, idx, val):
    """``np.minimum.at(out, idx, val)`` in one pass, as :func:`scatter_max`."""
    _scatter_extreme(out, idx, val, False)


def row_ranges(ptr, parts):
    """At most ``parts`` nonempty ranges ``(lo, hi)`` of the rows of the CSR
    pointer ``ptr``, of about equal entries each, in order."""
    nrows = len(ptr) - 1
    cuts = np.searchsorted(ptr, np.linspace(0, ptr[-1], parts + 1)[1:-1]).tolist()
    return [(lo, hi) for lo, hi in zip([0, *cuts], [*cuts, nrows]) if hi > lo]


@numba.njit(cache=True, nogil=True)
def max_row_length(ptr):
    """Longest row of a CSR pointer array (0 when empty)."""
    maxn = 0
    for g in range(len(ptr) - 1):
        if ptr[g + 1] - ptr[g] > maxn:
            maxn = ptr[g + 1] - ptr[g]
    return maxn
