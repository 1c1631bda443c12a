"""``python -m skfem_meshfree`` (the warmup command) and the numba cache fallback."""
import os
import subprocess
import sys
from pathlib import Path

import numba
import pytest

from skfem_meshfree import _cache
from skfem_meshfree.__main__ import STAGES, cache_dir, main

ROOT = Path(__file__).resolve().parents[1]


def test_help(capsys):
    with pytest.raises(SystemExit) as e:
        main(["--help"])
    assert e.value.code == 0
    assert "warmup" in capsys.readouterr().out
    with pytest.raises(SystemExit):
        main(["warmup", "--help"])
    out = capsys.readouterr().out
    assert all(s in out for s in STAGES)


def test_warmup_one_stage(capsys):
    # fast once the kernels are cached (the rest of the suite compiles the same ones)
    assert main(["warmup", "--only", "static2d"]) == 0
    out = capsys.readouterr().out
    assert "static2d" in out and "loaded from the cache" in out
    assert cache_dir() in out


def test_numba_cache_found():
    # numba's own search finds a writable folder here: nothing changed
    assert _cache.ensure_cache_dir() is None
    assert cache_dir() is not None


@pytest.mark.skipif(not hasattr(numba.config, "CACHE_LOCATOR_CLASSES"),
                    reason="numba without NUMBA_CACHE_LOCATOR_CLASSES")
def test_fallback_when_nothing_is_writable(tmp_path):
    # no writable cache folder for numba (the package's __pycache__ left out of the
    # search, the user folder under a plain file): the import still works, caching
    # in a private folder of the temporary directory
    blocker = tmp_path / "file"
    blocker.write_text("")
    env = {k: v for k, v in os.environ.items()
           if k not in ("NUMBA_CACHE_DIR", "XDG_CACHE_HOME")}
    env.update(HOME=str(blocker / "home"), TMPDIR=str(tmp_path),
               NUMBA_CACHE_LOCATOR_CLASSES="UserProvidedCacheLocator,UserWideCacheLocator",
               PYTHONPATH=str(ROOT))
    code = ("import numba, skfem_meshfree, skfem_meshfree._cache as c; "
            "assert c.FALLBACK_DIR == numba.config.CACHE_DIR, c.FALLBACK_DIR; "
            "print(c.FALLBACK_DIR)")
    r = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    path = Path(r.stdout.strip())
    assert path.parent == tmp_path and path.name.startswith("skfem_meshfree-numba-")
    if hasattr(os, "getuid"):
        assert path.stat().st_mode & 0o777 == 0o700
