"""The documentation: the Sphinx site builds without warnings, and no text of the
repository points at issue numbers or files outside it."""
import importlib
import re
import zlib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"

#: References that mean nothing to a reader of the package: issue numbers
#: ("issue 17", "issue #17", "issues 3 and 4"), a method file that is not part of
#: it, and paths out of the repository.
FORBIDDEN = {
    "an issue number": re.compile(r"\bissues?\s*#?\s*\d+", re.IGNORECASE),
    "METHOD.md": re.compile(r"\bMETHOD\.md\b"),
    "a path out of the repository": re.compile(r"\.\./shared\b"),
}


def _texts():
    files = [*DOCS.glob("*.md"), ROOT / "README.md", *ROOT.glob("examples/*.py"),
             *(ROOT / "skfem_meshfree").rglob("*.py"), *(ROOT / "tests").rglob("*.py")]
    this = Path(__file__).resolve()
    return sorted(f for f in files if f.is_file() and f.resolve() != this)


def _shown(f):
    f = Path(f).resolve()
    return f.relative_to(ROOT).as_posix() if f.is_relative_to(ROOT) else str(f)


def forbidden_references(files):
    """``(file, line number, what, line)`` of every forbidden reference in ``files``."""
    found = []
    for f in files:
        for i, line in enumerate(f.read_text(encoding="utf-8").splitlines(), 1):
            for what, pattern in FORBIDDEN.items():
                if pattern.search(line):
                    found.append((_shown(f), i, what, line.strip()))
    return found


def test_forbidden_patterns_catch_what_they_mean(tmp_path):
    f = tmp_path / "x.md"
    f.write_text("see issue 17\nsee Issue #4\nsee METHOD.md\nsee ../shared/notes\n"
                 "the issue is that 17 nodes\nmethod.md\n", encoding="utf-8")
    got = [(line, what) for _, line, what, _ in forbidden_references([f])]
    assert got == [(1, "an issue number"), (2, "an issue number"), (3, "METHOD.md"),
                   (4, "a path out of the repository")]


def test_no_issue_numbers_or_outside_references():
    found = forbidden_references(_texts())
    assert not found, "\n".join(f"{f}:{i}: {what}: {line}" for f, i, what, line in found)


# myst-parser reads attributes that Sphinx 9 deprecates (its warnings, not the site's)
@pytest.mark.filterwarnings("ignore:.*Check CHANGES for Sphinx API modifications")
def test_sphinx_site_builds_without_warnings(tmp_path):
    reason = 'the documentation needs pip install ".[docs]"'
    pytest.importorskip("sphinx", reason=reason)
    pytest.importorskip("numpydoc", reason=reason)
    pytest.importorskip("myst_parser", reason=reason)
    from sphinx.cmd.build import build_main

    out = tmp_path / "html"
    rc = build_main(["-W", "--keep-going", "-q", "-b", "html", "-d", str(tmp_path / "doctrees"),
                     str(DOCS), str(out)])
    assert rc == 0
    assert (out / "index.html").is_file()
    assert (out / "api.html").is_file()
    # every public name of the two packages documented exactly once (under
    # whichever path: a name re-exported from skfem_meshfree.errors counts there)
    documented = _documented_objects(out / "objects.inv")
    for module in ("skfem_meshfree", "skfem_meshfree.explicit"):
        mod = importlib.import_module(module)
        for name in mod.__all__:
            obj = getattr(mod, name)
            places = [full for full, o in documented if o is obj]
            assert len(places) == 1, f"{module}.{name} is documented at {places}"


def _documented_objects(inventory):
    """``(full name, object)`` of the Python classes, exceptions, functions and
    data that a Sphinx ``objects.inv`` documents (priority -1 entries are the
    canonical paths of objects documented under another one: left out)."""
    with open(inventory, "rb") as f:
        for _ in range(4):  # the header: format, project, version, compression
            f.readline()
        lines = zlib.decompress(f.read()).decode().splitlines()
    out = []
    for line in lines:
        name, role, priority = line.split(" ", 3)[:3]
        if priority != "-1" and role in ("py:class", "py:exception", "py:function",
                                         "py:data"):
            module, _, attr = name.rpartition(".")
            out.append((name, getattr(importlib.import_module(module), attr)))
    return out
