"""The package's layout rules: a TensorFlow-free half, no import cycles, no private names across
modules, every package installed. Read from the source (ast), so it runs without TensorFlow."""

import ast
import subprocess
import sys
from collections import defaultdict

import pytest
from conftest import REPO

PACKAGE = REPO / "navseg_keras"
# What a board runs: importing these must not import TensorFlow or Keras.
TF_FREE_ENTRY_POINTS = ("navseg_keras", "navseg_keras.lite.runtime", "navseg_keras.lite.video.runner",
                        "navseg_keras.lite.scoring.scores", "navseg_keras.lite.core.datasets", "navseg_keras.lite.masks.overlay",
                        "navseg_keras.lite.scoring.corruption_benchmark", "navseg_keras.model_files", "navseg_keras.evaluate",
                        "navseg_keras.profile", "navseg_keras.stream", "navseg_keras.robustness",
                        "navseg_keras.adapt", "navseg_keras.__main__", "navseg_keras.lite.labelling.annotations",
                        "navseg_keras.lite.labelling.selection", "navseg_keras.timing", "navseg_keras.bag",
                        "navseg_keras.lite.ros.rosbag", "navseg_keras.lite.ros.bagrun", "navseg_keras.lite.ros.ros2_zenoh",
                        "navseg_keras.lite.ros.foxglove_view", "navseg_keras.lite.scan",
                        "navseg_keras.lite.scan.scene", "navseg_keras.lite.recipe", "navseg_keras.lite.zoo.command",
                        "navseg_keras.lite.zoo.report", "navseg_keras.lite.zoo.entries")


def _modules():
    for path in sorted(PACKAGE.rglob("*.py")):
        name = ".".join(path.relative_to(REPO).with_suffix("").parts).removesuffix(".__init__")
        yield name, path, ast.parse(path.read_text())


def _imports(tree, top_level_only=False):
    """``(module, names)`` of every ``navseg_keras`` import; module-scope ones only if asked."""
    nodes = tree.body if top_level_only else ast.walk(tree)
    for node in nodes:
        if isinstance(node, ast.ImportFrom) and node.module and node.module.startswith("navseg_keras"):
            yield node.module, [alias.name for alias in node.names]
        elif isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.startswith("navseg_keras"):
                    yield alias.name, []


def _room(module):
    """``model``, ``training``, ...; inside the TensorFlow-free half its own rooms: ``lite.video``, ``lite.core``."""
    parts = module.split(".")
    if len(parts) > 2 and parts[1] == "lite":
        return f"lite.{parts[2]}"
    return parts[1] if len(parts) > 1 else "navseg_keras"


def _cycle(graph):
    """One cycle of ``graph`` (node -> set of nodes) as a list, or None."""
    state, stack = {}, []

    def visit(node):
        state[node] = "open"
        stack.append(node)
        for nxt in sorted(graph.get(node, ())):
            if state.get(nxt) == "open":
                return stack[stack.index(nxt):] + [nxt]
            if nxt not in state and (found := visit(nxt)):
                return found
        state[node] = "done"
        stack.pop()
        return None

    for node in sorted(graph):
        if node not in state and (found := visit(node)):
            return found
    return None


def test_lite_imports_nothing_outside_itself_nor_tensorflow():
    offenders = []
    for name, path, tree in _modules():
        if not name.startswith("navseg_keras.lite"):
            continue
        for node in ast.walk(tree):
            targets = []
            if isinstance(node, ast.ImportFrom) and node.module:
                targets = [node.module]
            elif isinstance(node, ast.Import):
                targets = [alias.name for alias in node.names]
            for target in targets:
                root = target.split(".")[0]
                if root in ("tensorflow", "keras", "tf_keras") or (
                        root == "navseg_keras" and not target.startswith("navseg_keras.lite")):
                    offenders.append(f"{path.relative_to(REPO)}: imports {target}")
    assert not offenders, offenders


def test_entry_points_of_the_base_install_do_not_import_tensorflow():
    code = (f"import importlib, sys; [importlib.import_module(m) for m in {TF_FREE_ENTRY_POINTS!r}]; "
            "bad = [m for m in ('tensorflow', 'keras') if m in sys.modules]; print(bad); sys.exit(1 if bad else 0)")
    result = subprocess.run([sys.executable, "-c", code], cwd=REPO, capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_no_import_cycles_between_rooms_or_modules():
    rooms, modules = defaultdict(set), defaultdict(set)
    known = {name for name, _, _ in _modules()}
    for name, _, tree in _modules():
        for target, _names in _imports(tree):
            if _room(target) != _room(name):
                rooms[_room(name)].add(_room(target))
        for target, names in _imports(tree, top_level_only=True):
            # ``from navseg_keras.lite.runtime import amx`` imports the module runtime.amx, not runtime's own code
            submodules = {f"{target}.{n}" for n in names} & known
            for imported in submodules or {target}:
                if imported != name:
                    modules[name].add(imported)
    assert _cycle(rooms) is None, f"rooms import each other in a cycle: {_cycle(rooms)}"
    assert _cycle(modules) is None, f"modules import each other in a cycle: {_cycle(modules)}"


def test_no_private_name_is_used_outside_its_module():
    offenders = []
    sources = [(f"{p.relative_to(REPO)}", ast.parse(p.read_text())) for p in
               [*PACKAGE.rglob("*.py"), *(REPO / "bench").glob("*.py"), *(REPO / "experiments").rglob("*.py")]]
    for where, tree in sources:
        for target, names in _imports(tree):
            offenders += [f"{where}: {target}.{n}" for n in names if n.startswith("_") and n != "__version__"]
            if any(part.startswith("_") and part != "__main__" for part in target.split(".")):
                offenders.append(f"{where}: {target}")
    assert not offenders, offenders


def test_scripts_do_not_edit_sys_path():
    scripts = [*(REPO / "bench").glob("*.py"), *(REPO / "experiments").rglob("*.py")]
    assert scripts
    assert not [str(p.relative_to(REPO)) for p in scripts if "sys.path" in p.read_text()]


def test_scripts_share_code_through_the_library_not_each_other():
    """bench/ and experiments/ scripts import the package, never one another by bare name."""
    scripts = [*(REPO / "bench").glob("*.py"), *(REPO / "experiments").rglob("*.py")]
    stems = {p.stem for p in scripts}
    offenders = [f"{p.relative_to(REPO)} imports {target}" for p in scripts
                 for target, _names in _imports(ast.parse(p.read_text())) if target.split(".")[0] in stems]
    assert not offenders, offenders


def test_every_package_is_installed():
    tomllib = pytest.importorskip("tomllib", reason="tomllib is in the standard library from Python 3.11")
    listed = set(tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(REPO).parts) for p in PACKAGE.rglob("__init__.py")}
    assert found | {"navseg_keras.configs"} == listed
    assert sorted((REPO / "configs").glob("*.yaml"))


def test_every_error_class_of_the_package_derives_from_the_one_user_error():
    """One base for user-facing errors: the command layer turns each into one line (run_main)."""
    offenders = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.name.endswith("Error") and node.name[0] != "_" \
                    and node.name != "UserError":
                bases = {getattr(b, "id", getattr(b, "attr", "")) for b in node.bases}
                if not bases & {"UserError", "DatasetError", "ConfigError", "OutputError", "ExportError"}:
                    offenders.append(f"{path.relative_to(REPO)}: {node.name}({', '.join(sorted(bases))})")
    assert not offenders, offenders


def _name_bases(name):
    """``profiling`` -> {profiling, profil}, ``adaptation`` -> {adaptation, adapt, adaptat}: what a name
    means, with and without an ending that makes a noun or a verb or a plural of it."""
    return {name} | {name.removesuffix(ending) for ending in ("ation", "ion", "ing", "s", "e")
                     if name.endswith(ending) and len(name) - len(ending) >= 4}


def _names_clash(a, b):
    return bool(_name_bases(a) & _name_bases(b))


def _module_names():
    """``(dotted name, floor, name, is_package)`` of every module and package of the package."""
    for name, path, _ in _modules():
        parts = name.split(".")
        if path.name == "__main__.py" or len(parts) == 1:
            continue
        yield name, ".".join(parts[:-1]), parts[-1], path.name == "__init__.py"


def test_no_two_modules_on_different_floors_share_a_name():
    """``python -m navseg_keras.stream`` and ``lite/stream.py``, ``prune.py`` and ``training/pruning.py``:
    a reader cannot tell which one a name means. Packages clash only on the very same name."""
    names = list(_module_names())
    clashes = [f"{a} and {b}" for i, (a, floor_a, name_a, pkg_a) in enumerate(names)
               for b, floor_b, name_b, pkg_b in names[i + 1:]
               if floor_a != floor_b and (name_a == name_b or (not pkg_a and not pkg_b and _names_clash(name_a, name_b)))]
    assert not clashes, clashes


@pytest.mark.parametrize(("a", "b"), [("stream", "stream"), ("prune", "pruning"), ("profile", "profiling"),
                                      ("adapt", "adaptation"), ("evaluate", "evaluation"), ("backend", "backends"),
                                      ("predictor", "predictors")])
def test_the_name_rule_catches_the_pairs_the_layout_had(a, b):
    assert _names_clash(a, b)


@pytest.mark.parametrize(("a", "b"), [("scores", "scoring"), ("camera", "camera_files"), ("labels", "selection"),
                                      ("train", "fit"), ("bag", "bagrun")])
def test_the_name_rule_lets_distinct_names_be(a, b):
    assert not _names_clash(a, b)


def test_no_module_grows_past_what_one_reader_holds():
    """A module past 400 lines is split by what its parts do (lite/runtime.py became modelfile,
    backends, delegation and runtime; lite/scan/camera.py gave its file formats to camera_files)."""
    long = [f"{path.relative_to(REPO)}: {n} lines" for _, path, _ in _modules()
            if (n := len(path.read_text().splitlines())) > 400]
    assert not long, long
