"""The package's imports point down the layers of docs/design.md (section 2), never to a
private name of another module, and form no cycle.

The imports are read with ``ast`` from the source files (every ``import`` statement, also
those inside functions), so nothing is imported or run. A module may import modules of its
own layer and of the layers below; a private name (leading underscore) of another module of
the package may not be imported, nor read as an attribute of an imported module (a private
*module* such as ``_numba`` is meant to be imported: its public names may be used).
"""

import ast
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "intervalws"

# docs/design.md section 2, bottom (0) to top; keep both in step
LAYERS = {
    0: ("interval", "_numba"),                                    # scalar kernels, numba options
    1: ("model", "modelfields", "parser", "exact", "errors", "functions"),  # models, parsing
    2: ("codegen", "build", "printer"),                           # sympy -> numba kernels
    3: ("solve", "problem", "sheets", "solve_kernels"),           # Problem/System, Krawczyk
    4: ("graph", "connectivity", "boxes"),                        # box sets, adjacency
    5: ("regions", "images", "paving", "setinv", "paver"),                           # pavers
    6: ("maps", "legs"),                                          # map front end
    7: ("design", "design_dkp", "design_aspects", "accuracy", "cusps", "characteristic",
        "assembly", "aspects",
        "points", "trajectory", "cuspboxes", "kinematics", "continuation", "accuracy_bounds",
        "accuracy_map", "assembly_search", "uniqueness", "cusp_whitney"),         # analyses
    8: ("cli", "cli_accuracy", "cli_design", "cli_args", "report", "plotting",
        "plotting_base", "plotting_views", "export", "accuracy_report"),  # front ends
}
LAYER_OF = {m: level for level, mods in LAYERS.items() for m in mods}
ROOT_MODULE = "__init__"          # the package root re-exports from every layer

# Known violations that other work of issue 16 is removing, each with its reason. The list
# must end empty; an entry that no longer occurs fails the test (so it is taken out).
ALLOWED = {}


def _modules():
    return sorted(p.stem for p in PACKAGE.glob("*.py"))


def _imports(module):
    """(line, imported module, imported name or None) of every import of the package's own
    modules in ``module``, and (line, module, attribute) of every private attribute read on a
    name bound to one of the package's modules."""
    path = PACKAGE / f"{module}.py"
    tree = ast.parse(path.read_text(encoding="utf-8"), filename=str(path))
    own = set(_modules())
    out, bound = [], {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level == 0 and not (node.module or "").startswith("intervalws"):
                continue
            if node.level > 1:
                raise AssertionError(f"{module}:{node.lineno}: relative import above the "
                                     "package")
            parts = (node.module or "").split(".")
            if node.level == 0:
                parts = parts[1:]           # drop "intervalws"
            target = parts[0] if parts and parts[0] else None
            for alias in node.names:
                if target is None:          # from . import mod
                    if alias.name in own:
                        out.append((node.lineno, alias.name, None))
                        bound[alias.asname or alias.name] = alias.name
                else:
                    out.append((node.lineno, target, alias.name))
        elif isinstance(node, ast.Import):
            for alias in node.names:
                parts = alias.name.split(".")
                if parts[0] == "intervalws" and len(parts) > 1:
                    out.append((node.lineno, parts[1], None))
                    if alias.asname:
                        bound[alias.asname] = parts[1]
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in bound and _private(node.attr)):
            out.append((node.lineno, bound[node.value.id], node.attr))
    return out


def _private(name):
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _violations():
    own = set(_modules())
    found = {}
    for module in _modules():
        if module == ROOT_MODULE:
            continue
        for line, target, name in _imports(module):
            if target == module:
                continue
            if target in LAYER_OF and LAYER_OF[target] > LAYER_OF.get(module, 99):
                found.setdefault((module, target, "layer"), []).append(line)
            if name is not None and _private(name) and name not in own:
                found.setdefault((module, target, name), []).append(line)
    return found


def test_every_module_has_a_layer():
    missing = [m for m in _modules() if m != ROOT_MODULE and m not in LAYER_OF]
    assert not missing, ("modules without a layer (add them to LAYERS here and to section 2 "
                         "of docs/design.md): " + ", ".join(missing))
    gone = sorted(set(LAYER_OF) - set(_modules()))
    assert not gone, "LAYERS names modules that do not exist: " + ", ".join(gone)


def test_imports_point_down_and_use_public_names():
    found = _violations()
    unexpected = [f"{m}:{','.join(map(str, lines))} imports "
                  + (f"{t} (layer {LAYER_OF[t]} above {LAYER_OF[m]})" if what == "layer"
                     else f"the private name {t}.{what}")
                  for (m, t, what), lines in sorted(found.items())
                  if (m, t, what) not in ALLOWED]
    assert not unexpected, "\n".join(unexpected)
    stale = sorted(set(ALLOWED) - set(found))
    assert not stale, f"allowed violations that no longer occur (remove them): {stale}"


def test_no_import_cycles():
    graph = {m: {t for _, t, _ in _imports(m) if t != m} for m in _modules()
             if m != ROOT_MODULE}
    state, cycles = {}, []

    def visit(m, stack):
        state[m] = "open"
        stack.append(m)
        for t in sorted(graph.get(m, ())):
            if state.get(t) == "open":
                cycles.append(stack[stack.index(t):] + [t])
            elif t not in state:
                visit(t, stack)
        stack.pop()
        state[m] = "done"

    for m in sorted(graph):
        if m not in state:
            visit(m, [])
    unexpected = [c for c in cycles if tuple(c) not in ALLOWED_CYCLES]
    assert not unexpected, "import cycles: " + "; ".join(" -> ".join(c) for c in unexpected)
    stale = sorted(set(ALLOWED_CYCLES) - {tuple(c) for c in cycles})
    assert not stale, f"allowed cycles that no longer occur (remove them): {stale}"


# known cycles being removed (same rule as ALLOWED)
ALLOWED_CYCLES = {}


def test_the_checker_sees_violations(tmp_path, monkeypatch):
    # the checks themselves: a fake package with one upward import and one private name
    for name, text in (("interval", "from .maps import map_workspace\n"),
                       ("maps", "from . import interval\nx = interval._secret\n"),
                       ("solve", "from .maps import _helper\n")):
        (tmp_path / f"{name}.py").write_text(text)
    monkeypatch.setattr(__import__(__name__), "PACKAGE", tmp_path)
    found = _violations()
    assert ("interval", "maps", "layer") in found
    assert ("maps", "interval", "_secret") in found
    assert ("solve", "maps", "layer") in found and ("solve", "maps", "_helper") in found
    assert ("maps", "interval", "layer") not in found


def test_readme_layout_describes_the_tree():
    # the README's layout section names every module of the table above and every
    # top-level folder of the repository (and nothing that does not exist)
    import re
    root = PACKAGE.parent
    text = (root / "README.md").read_text(encoding="utf-8")
    section = text[text.index("\n## Layout"):]
    section = section[:section.find("\n## ", 1)] if "\n## " in section[1:] else section
    named = set(re.findall(r"`(\w+)\.py`", section))
    assert named == set(LAYER_OF), (sorted(set(LAYER_OF) - named), sorted(named - set(LAYER_OF)))
    listed = set(re.findall(r"^(\S+?)/?\s{2,}", section.split("```")[1], re.M))
    assert listed == {"pyproject.toml", "intervalws", "models", "tests", "benchmarks", "docs",
                      "README.md"}
    assert all((root / p).exists() for p in listed)
    assert sorted(p.name for p in (root / "models").glob("*.toml"))   # the built-in robots
