"""The plan of the package: the layers point one way (a module imports only modules of its own layer or
below, an import inside a function included), no import cycle among the project's modules, kernels/primitives.py imports no other kernel module, every kernel's parameters are grouped
under the comments of MuJoCo Warp's convention, and the tests import public names only."""

import ast
import inspect
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# source folder -> installed package (pyproject.toml's package-dir)
PACKAGES = {"rollsim": "rollsim", "kernels": "rollsim.kernels", "scenes": "rollsim.scenes"}
GROUPS = ("# Model:", "# State in:", "# In:", "# State out:", "# Out:")


def project_modules() -> dict[str, Path]:
    mods = {}
    for folder, pkg in PACKAGES.items():
        for path in sorted((ROOT / folder).rglob("*.py")):
            parts = list(path.relative_to(ROOT / folder).with_suffix("").parts)
            if parts[-1] == "__init__":
                parts = parts[:-1]
            mods[".".join([pkg, *parts])] = path
    return mods


def imports_of(name: str, path: Path, known: set[str]) -> set[str]:
    """The project modules that ``name`` imports, anywhere in its file (``from X import y`` names the
    module X.y when that is a module, else X; relative imports resolved against the package)."""
    is_pkg = path.name == "__init__.py"
    package = name if is_pkg else name.rpartition(".")[0]
    out = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            targets = [f"{mod}.{a.name}" if f"{mod}.{a.name}" in known else mod for a in node.names]
        else:
            continue
        for t in targets:
            while t and t not in known:  # a name inside a module: the module
                t = t.rpartition(".")[0]
            if t and t != name:
                out.add(t)
    return out


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state, stack = {}, []

    def visit(u):
        state[u] = 1
        stack.append(u)
        for v in sorted(graph[u]):
            if state.get(v) == 1:
                return stack[stack.index(v):] + [v]
            if v not in state:
                found = visit(v)
                if found:
                    return found
        stack.pop()
        state[u] = 2
        return None

    for u in sorted(graph):
        if u not in state:
            found = visit(u)
            if found:
                return found
    return None


def import_graph() -> dict[str, set[str]]:
    mods = project_modules()
    known = set(mods)
    return {name: imports_of(name, path, known) for name, path in mods.items()}


def test_no_import_cycle_among_the_projects_modules():
    graph = import_graph()
    assert len(graph) > 30
    assert find_cycle(graph) is None, " -> ".join(find_cycle(graph))


# the layers, bottom up (docs/design.md): a module may import its own layer and those below it
LAYERS = ("kernels", "base", "engine", "measure", "io", "scenes", "runs", "studies", "app")
# the base layer: the modules at the top of the rollsim package, every other module lives in a layer's folder
BASE = {"rollsim._warp", "rollsim.errors", "rollsim.params", "rollsim.progress"}


def layer_of(module: str) -> int:
    """The layer of a project module: rollsim.kernels.*, rollsim.engine.*, rollsim.measure.*, rollsim.io.*,
    rollsim.scenes.*, rollsim.runs.*, rollsim.studies.*, rollsim.app.* (and ``python -m rollsim``, which is
    the command line); the modules at the top of the rollsim package are the base, and the package itself
    (``import rollsim as rs``, which gathers the engine's and the measurements' names) ranks with measure."""
    parts = module.split(".")
    if module == "rollsim.__main__":
        return LAYERS.index("app")
    if module == "rollsim":
        return LAYERS.index("measure")
    if len(parts) > 1 and parts[1] in LAYERS:
        return LAYERS.index(parts[1])
    return LAYERS.index("base")


def upward_imports(graph: dict[str, set[str]]) -> list[str]:
    """Every import that climbs a layer, as 'importer (layer) -> imported (layer)'."""
    return sorted(f"{a} ({LAYERS[layer_of(a)]}) -> {b} ({LAYERS[layer_of(b)]})"
                  for a, deps in graph.items() for b in deps if layer_of(b) > layer_of(a))


def test_the_layers_point_one_way():
    graph = import_graph()
    assert {LAYERS[layer_of(m)] for m in graph} == set(LAYERS)
    assert upward_imports(graph) == []


def test_every_host_module_lives_in_a_layers_folder():
    """The top of the rollsim package holds the base only (errors, params, progress, the Warp settings):
    a new engine or measurement module goes into its folder, where the layer check ranks it."""
    top = {m for m in import_graph() if m.count(".") <= 1 and not m.startswith(tuple(f"rollsim.{x}" for x in LAYERS))}
    assert top - {"rollsim", "rollsim.__main__"} == BASE
    assert {p.name for p in (ROOT / "rollsim").iterdir() if p.is_dir() and p.name != "__pycache__"} \
        == {"engine", "measure", "io", "runs", "studies", "app"}


def test_the_public_api_keeps_its_names():
    """``import rollsim as rs`` gives the engine's classes, and the folders give them too: one object each."""
    import rollsim as rs
    from rollsim import engine, measure
    from rollsim.engine.solver import Solver
    from rollsim.measure.repose import angle_of_repose

    for name in rs.__all__:
        assert getattr(rs, name) is not None, name
        if name in engine.__all__:
            assert getattr(rs, name) is getattr(engine, name), name
    assert rs.Solver is Solver and rs.engine is engine and rs.measure is measure
    assert measure.angle_of_repose is angle_of_repose
    for pkg in (engine, measure):
        assert all(getattr(pkg, n).__module__.startswith(pkg.__name__) for n in pkg.__all__)


def test_the_layer_check_finds_an_upward_import_inside_a_function(tmp_path):
    """A study that imports the command line inside a function, and a scene that imports a study at its
    top: both are found (the check reads the same files the real graph is made from)."""
    study = tmp_path / "study.py"
    study.write_text("def f():\n    from ..app import cli\n    return cli\n")
    scene = tmp_path / "scene.py"
    scene.write_text("from rollsim.studies import sweep\n")
    known = {"rollsim.app.cli", "rollsim.studies.sweep", "rollsim.studies.probe", "rollsim.scenes.probe"}
    graph = {"rollsim.studies.probe": imports_of("rollsim.studies.probe", study, known),
             "rollsim.scenes.probe": imports_of("rollsim.scenes.probe", scene, known)}
    assert upward_imports(graph) == ["rollsim.scenes.probe (scenes) -> rollsim.studies.sweep (studies)",
                                     "rollsim.studies.probe (studies) -> rollsim.app.cli (app)"]


def test_the_cycle_finder_finds_a_cycle():
    assert find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]
    assert find_cycle({"a": {"b"}, "b": set()}) is None


def test_the_kernel_primitives_import_no_other_kernel_module():
    graph = import_graph()
    assert not {m for m in graph["rollsim.kernels.primitives"] if m.startswith("rollsim")}
    # and kernels/ never reaches into the host package
    for name, deps in graph.items():
        if name.startswith("rollsim.kernels"):
            assert all(d.startswith("rollsim.kernels") for d in deps), (name, deps)


def kernels_of_the_project():
    """Every Warp kernel the kernel modules define or make, for a law with every feature."""
    from rollsim.kernels import monitor, neighbours, particles
    from rollsim.kernels.contact_law import ContactLaw
    from rollsim.kernels.step import Way, step_kernels

    law = ContactLaw(tangential=True, rolling=("cdt", "epsd", "paper", "viscous"), pairs=True,
                     periodic=(True, False, False))
    walls = ContactLaw(tangential=True, rolling=("epsd",))
    found = [*step_kernels(walls, Way.WALLS), *step_kernels(law, Way.THREADS), *step_kernels(law, Way.TWO_PASS),
             *neighbours.make_grid_kernels(law), monitor.make_monitor_kernel(law), particles.make_particle_kernels(law),
             particles.make_energy_kernel(law), neighbours.clear_cells, neighbours.end_step,
             neighbours.request_rebuild, neighbours.mark_deferred, monitor.advance_step]
    return {k.key: k for k in found}


def parameter_groups(kernel) -> list[tuple[str, list[str]]]:
    """The kernel's parameters as (group comment, names) in the order of its signature."""
    src = inspect.getsource(kernel.func)
    lines = src.splitlines()
    start = next(i for i, line in enumerate(lines) if line.lstrip().startswith("def "))
    groups, depth = [], 0
    for line in lines[start:]:
        stripped = line.strip()
        if stripped.startswith("#"):
            if stripped in GROUPS:
                groups.append((stripped, []))
            continue
        if stripped.startswith("def "):
            stripped = stripped.split("(", 1)[1]
        if stripped.startswith(")"):
            break
        name = stripped.split(":", 1)[0].strip()
        if name and depth == 0:
            if not groups:
                groups.append(("(none)", []))
            groups[-1][1].append(name)
        if stripped.endswith("):") or stripped.endswith(") -> None:"):
            break
    return groups


@pytest.mark.parametrize("name", sorted(kernels_of_the_project()))
def test_every_kernel_groups_its_parameters(name):
    kernel = kernels_of_the_project()[name]
    groups = parameter_groups(kernel)
    names = [n for _, ns in groups for n in ns]
    params = list(inspect.signature(kernel.func).parameters)
    assert names == params, (name, names, params)
    heads = [g for g, _ in groups]
    assert "(none)" not in heads, f"{name}: parameters before the first group comment"
    assert len(set(heads)) == len(heads), f"{name}: a group appears twice: {heads}"
    order = [GROUPS.index(h) for h in heads]
    assert order == sorted(order), f"{name}: groups out of order: {heads}"
    assert all(ns for _, ns in groups), f"{name}: an empty group"


def test_the_signature_check_notices_ungrouped_parameters():
    import warp as wp

    @wp.kernel(enable_backward=False, module="unique")
    def ungrouped(a: wp.array(dtype=float), b: int):
        a[0] = float(b)

    assert parameter_groups(ungrouped)[0][0] == "(none)"


def test_tests_import_public_names_only():
    private = []
    for path in sorted((ROOT / "tests").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("rollsim"):
                private += [f"{path.name}: {node.module}.{a.name}" for a in node.names
                            if a.name.startswith("_") and a.name != "__version__"]
    assert not private, private


def test_the_house_stays_in_order():
    """The README stays short (the figures live in the generated pages), no scene or study module grows
    past 500 lines (the contact law, kernels/, is one file on purpose), and every script in bench/ is
    named by a page in docs/ (the page it regenerates)."""
    assert len((ROOT / "README.md").read_bytes()) <= 12000  # wc -c
    long = {str(p.relative_to(ROOT)): n for folder in ("scenes", "rollsim/studies")
            for p in (ROOT / folder).rglob("*.py") if (n := len(p.read_text().splitlines())) > 500}
    assert not long, long
    pages = "\n".join(p.read_text() for p in (ROOT / "docs").rglob("*.md"))
    unnamed = [p.name for p in sorted((ROOT / "bench").glob("*.py")) if f"bench/{p.name}" not in pages]
    assert not unnamed, unnamed
    assert not [p for p in (ROOT / "bench").iterdir() if p.is_dir() and p.name != "__pycache__"]


def test_every_package_is_installed():
    """pyproject.toml lists its packages by name: a folder of modules it does not list would work in an
    editable install and be missing from a built wheel."""
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {name for name, path in project_modules().items() if path.name == "__init__.py"}
    assert listed == found, (sorted(found - listed), sorted(listed - found))
