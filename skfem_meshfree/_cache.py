"""Where numba caches the package's compiled kernels.

Every kernel is ``@njit(cache=True)``; numba picks the cache folder per source file,
the first of: ``NUMBA_CACHE_DIR`` if set, the package's own ``__pycache__`` if it is
writable, else a user-wide folder (``$XDG_CACHE_HOME/numba``, by default
``~/.cache/numba``).  So a read-only install (system site-packages, a shared venv)
still caches, in the user's folder.  Only where none of these is writable does numba
refuse to decorate a cached function, which would make ``import skfem_meshfree`` fail;
:func:`ensure_cache_dir` then points numba at a private folder in the temporary
directory.  It runs when this module is imported, which ``skfem_meshfree/__init__.py``
does before any kernel module (it sets ``numba.config.CACHE_DIR``, which numba reads
when a function is decorated; numba itself may be imported earlier).
"""
import os
import stat
import tempfile


def _probe():
    """A function in the package's folder: numba locates its cache like the kernels'."""


def ensure_cache_dir():
    """Make sure numba can cache the kernels; the folder chosen here, or None.

    None when numba's own search (``NUMBA_CACHE_DIR``, the package's ``__pycache__``,
    the user cache folder) finds a writable folder: nothing is changed.  Otherwise
    ``numba.config.CACHE_DIR`` is set to a per-user folder in the temporary directory
    (``skfem_meshfree-numba-<uid>``, mode 0700, used only if this user owns it and no
    one else can write to it; else a fresh private one) and that folder is returned.
    """
    from numba.core import config
    from numba.core.caching import FunctionCache

    try:
        FunctionCache(_probe)
        return None
    except RuntimeError:  # "cannot cache function ...: no locator available"
        pass
    path = _private_dir()
    if path is not None:
        config.CACHE_DIR = path
    return path


def _private_dir():
    uid = os.getuid() if hasattr(os, "getuid") else None
    who = "user" if uid is None else uid
    base = os.path.join(tempfile.gettempdir(), f"skfem_meshfree-numba-{who}")
    try:
        os.makedirs(base, mode=0o700, exist_ok=True)
        st = os.lstat(base)
        if (stat.S_ISDIR(st.st_mode) and (uid is None or st.st_uid == uid)
                and not st.st_mode & (stat.S_IWGRP | stat.S_IWOTH)):
            tempfile.TemporaryFile(dir=base).close()
            return base
    except OSError:
        pass
    try:
        return tempfile.mkdtemp(prefix="skfem_meshfree-numba-")
    except OSError:
        return None


#: the folder :func:`ensure_cache_dir` chose at import, None where numba's own was used
FALLBACK_DIR = ensure_cache_dir()
