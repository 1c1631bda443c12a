"""The package's layering, checked on its source (an ``ast`` walk, nothing imported).

Rules:

1. no import circle between the package's modules;
2. no import from a later stage of the pipeline (:data:`STAGES`);
3. ``explicit/`` imports of the core only through its declared seams
   (:data:`EXPLICIT_SEAMS`);
4. no assignment to a scikit-fem attribute outside ``_skfem_hooks.py``;
5. no intra-package import inside a function (an import that is lazy to dodge
   a circle hides one);
6. the package's own code never imports a deprecated alias module (a shim whose
   docstring starts with "Deprecated alias").

Each rule is shown failing on a deliberately broken copy of the package.
"""
import ast
import shutil
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "skfem_meshfree"

#: Pipeline stages of the core, bottom first: a module may import from its own
#: stage or an earlier one.  Keys are top-level modules or packages of
#: ``skfem_meshfree``; ``explicit`` is the last stage (and has its own rules).
STAGES = [
    {"errors", "_csr", "_threads", "_cache"},
    {"geometry", "topology", "tables"},
    {"supports"},
    {"neighbours"},
    {"checks"},
    {"zones"},
    {"shape", "integration"},
    {"layout"},
    {"probes", "blocks", "nodal"},
    {"basis", "facet"},
    {"assembly", "_skfem_hooks"},
    {"mass", "operators", "nitsche", "constraints", "solvers"},
    {"__init__"},
    {"explicit"},
    {"__main__"},
]

#: The only core modules ``explicit/`` may import.
EXPLICIT_SEAMS = {"tables", "geometry", "_csr", "_threads", "errors"}

#: The only file that may assign to scikit-fem classes.
HOOKS = "_skfem_hooks.py"


def _module_name(path, root):
    rel = path.relative_to(root).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__" and len(parts) > 1:
        parts = parts[:-1]
    return ".".join(parts)


def _is_package(path):
    return path.name == "__init__.py"


def _resolve(module, node, is_pkg):
    """Dotted names (relative to the package root) that an import node reads."""
    if isinstance(node, ast.Import):
        return [a.name[len("skfem_meshfree."):] for a in node.names
                if a.name.startswith("skfem_meshfree.")]
    if node.level == 0:
        if node.module and node.module.startswith("skfem_meshfree"):
            base = node.module[len("skfem_meshfree"):].lstrip(".")
        else:
            return []
    else:
        pkg = module.split(".") if is_pkg else module.split(".")[:-1]
        if module == "__init__":
            pkg = []
        up = node.level - 1
        if up > len(pkg):
            return []
        base = ".".join(pkg[:len(pkg) - up] + ([node.module] if node.module else []))
    if node.module is None:  # from . import a, b
        return [f"{base}.{a.name}".lstrip(".") for a in node.names]
    return [base]


def _known(name, modules):
    """The longest known module that ``name`` names (``a.b.c`` -> ``a.b``)."""
    parts = name.split(".")
    for k in range(len(parts), 0, -1):
        cand = ".".join(parts[:k])
        if cand in modules:
            return cand
    return None


def _top(name):
    return name.split(".")[0]


def _stage(top):
    for i, group in enumerate(STAGES):
        if top in group:
            return i
    return None


def _deprecated(tree):
    doc = ast.get_docstring(tree) or ""
    return doc.startswith("Deprecated alias")


def _skfem_names(tree):
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names
                      if a.name.split(".")[0] == "skfem"}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module and \
                node.module.split(".")[0] == "skfem":
            names |= {a.asname or a.name for a in node.names}
    return names


def _root_name(node):
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None


_TREES = {}


def _parsed(text):
    """The syntax tree of a source text (parsed once per text: the broken copies
    differ from the package in one file)."""
    tree = _TREES.get(text)
    if tree is None:
        tree = _TREES[text] = ast.parse(text)
    return tree


def layering_violations(root):
    """Every breach of the module docstring's rules in the package at ``root``."""
    root = Path(root)
    files = {p: _parsed(p.read_text()) for p in sorted(root.rglob("*.py"))}
    modules = {_module_name(p, root): p for p in files}
    shims = {m for m, p in modules.items() if _deprecated(files[p])}
    edges = {m: set() for m in modules}
    out = []
    for mod, path in modules.items():
        tree = files[path]
        rel = path.relative_to(root)
        for node in ast.walk(tree):
            if not isinstance(node, (ast.Import, ast.ImportFrom)):
                continue
            for name in _resolve(mod, node, _is_package(path)):
                target = _known(name, modules)
                if target is None or target == mod:
                    continue
                edges[mod].add(target)
                if target in shims and mod not in shims:
                    out.append(f"{rel}: imports the deprecated alias {target}")
        # 5: intra-package imports inside functions
        for fn in ast.walk(tree):
            if isinstance(fn, (ast.FunctionDef, ast.AsyncFunctionDef)):
                for node in ast.walk(fn):
                    if isinstance(node, (ast.Import, ast.ImportFrom)) and \
                            _resolve(mod, node, _is_package(path)):
                        out.append(f"{rel}:{node.lineno}: import of the package inside "
                                   f"function {fn.name}")
        # 4: assignments to scikit-fem attributes
        if rel.as_posix() != HOOKS:
            sk = _skfem_names(tree)
            for node in ast.walk(tree):
                targets = []
                if isinstance(node, ast.Assign):
                    targets = node.targets
                elif isinstance(node, (ast.AugAssign, ast.AnnAssign)):
                    targets = [node.target]
                elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and \
                        node.func.id in ("setattr", "delattr") and node.args:
                    if _root_name(node.args[0]) in sk:
                        out.append(f"{rel}:{node.lineno}: {node.func.id} on a scikit-fem "
                                   "object outside " + HOOKS)
                for t in targets:
                    if isinstance(t, ast.Attribute) and _root_name(t) in sk:
                        out.append(f"{rel}:{node.lineno}: assigns to a scikit-fem attribute "
                                   f"outside {HOOKS}")
    # 2, 3: stages and explicit seams
    for mod, targets in edges.items():
        if mod in shims:
            continue
        src_top = _top(mod) if mod != "__init__" else "__init__"
        for target in targets:
            dst_top = _top(target)
            if src_top == "explicit":
                if dst_top != "explicit" and dst_top not in EXPLICIT_SEAMS:
                    out.append(f"{mod}: explicit/ imports the core module {target} (seams: "
                               f"{sorted(EXPLICIT_SEAMS)})")
                continue
            s, d = _stage(src_top), _stage(dst_top)
            if s is None:
                out.append(f"{mod}: module {src_top} has no stage in STAGES")
            elif d is None:
                out.append(f"{mod}: imports {target}, which has no stage in STAGES")
            elif d > s:
                out.append(f"{mod}: imports {target} from a later stage")
    # 1: circles (depth-first search on the module graph)
    colour = dict.fromkeys(edges, 0)
    stack = []

    def visit(m):
        colour[m] = 1
        stack.append(m)
        for n in sorted(edges[m]):
            if colour[n] == 1:
                cyc = stack[stack.index(n):] + [n]
                out.append("import circle: " + " -> ".join(cyc))
            elif colour[n] == 0:
                visit(n)
        stack.pop()
        colour[m] = 2
    for m in sorted(edges):
        if colour[m] == 0:
            visit(m)
    return out


def test_the_package_keeps_its_layering():
    assert layering_violations(PACKAGE) == []


@pytest.fixture
def broken(tmp_path):
    """A copy of the package, and a function that appends code to one of its files."""
    root = tmp_path / "skfem_meshfree"
    shutil.copytree(PACKAGE, root, ignore=shutil.ignore_patterns("__pycache__"))

    def add(rel, code):
        p = root / rel
        p.write_text(p.read_text() + "\n" + code + "\n")
        return layering_violations(root)
    return add


def test_a_circle_is_found(broken):
    found = broken("_csr.py", "from ._threads import force_threads")
    found = broken("_threads.py", "from ._csr import row_ranges")
    assert any(v.startswith("import circle:") and "_csr" in v and "_threads" in v
               for v in found)


def test_an_import_from_a_later_stage_is_found(broken):
    found = broken("tables.py", "from .basis import MeshfreeBasis")
    assert any("tables: imports basis from a later stage" in v for v in found)


def test_explicit_importing_the_core_outside_its_seams_is_found(broken):
    found = broken("explicit/output.py", "from ..assembly import set_fast_assembly")
    assert any("explicit/ imports the core module assembly" in v for v in found)


def test_assigning_to_scikit_fem_outside_the_hooks_is_found(broken):
    found = broken("mass.py", "from skfem import BilinearForm\nBilinearForm.assemble = None")
    assert any(v.startswith("mass.py:") and "scikit-fem attribute" in v for v in found)
    found = broken("nodal.py", "import skfem\nsetattr(skfem.Basis, 'x', 1)")
    assert any(v.startswith("nodal.py:") and "setattr" in v for v in found)


def test_an_import_inside_a_function_is_found(broken):
    found = broken("mass.py", "def _late():\n    from .basis import MeshfreeBasis\n    return 1")
    assert any("inside function _late" in v for v in found)


def test_importing_a_deprecated_alias_is_found(broken, tmp_path):
    (tmp_path / "skfem_meshfree" / "old_name.py").write_text(
        '"""Deprecated alias of skfem_meshfree.errors, kept for one release."""\n'
        "from .errors import MeshfreeError  # noqa: F401\n")
    found = broken("mass.py", "from .old_name import MeshfreeError")
    assert any("imports the deprecated alias old_name" in v for v in found)


#: Largest file (lines) and function (lines, docstring included) in the package.
MAX_FILE_LINES, MAX_FUNCTION_LINES = 450, 80


def size_violations(root):
    """Files over :data:`MAX_FILE_LINES` and functions over :data:`MAX_FUNCTION_LINES`."""
    out = []
    for p in sorted(Path(root).rglob("*.py")):
        text = p.read_text()
        rel = p.relative_to(root)
        if text.count("\n") > MAX_FILE_LINES:
            out.append(f"{rel}: {text.count(chr(10))} lines")
        for node in ast.walk(_parsed(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > MAX_FUNCTION_LINES:
                    out.append(f"{rel}:{node.lineno}: function {node.name} has {n} lines")
    return out


def test_files_and_functions_stay_small():
    assert size_violations(PACKAGE) == []


def test_a_long_function_is_found(broken, tmp_path):
    body = "\n".join(f"    x{i} = {i}" for i in range(MAX_FUNCTION_LINES))
    broken("mass.py", f"def _long():\n{body}\n    return 0")
    found = size_violations(tmp_path / "skfem_meshfree")
    assert any("function _long has" in v for v in found)
    assert any(v.startswith("mass.py:") for v in found)


def test_model_run_delegates_to_the_driver():
    """``Model.run`` stays a short face over ``explicit/run.py``: its body
    (after the docstring, which documents every argument) is under 10 lines,
    the whole under 50."""
    tree = ast.parse((PACKAGE / "explicit" / "model.py").read_text())
    model = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Model")
    run = next(n for n in model.body if isinstance(n, ast.FunctionDef) and n.name == "run")
    assert run.end_lineno - run.lineno + 1 < 50
    assert run.end_lineno - run.body[1].lineno + 1 < 10
    calls = {n.func.attr for n in ast.walk(run) if isinstance(n, ast.Call)
             and isinstance(n.func, ast.Attribute)}
    assert {"StepControl", "run"} <= calls
