"""The package's folders are layers (docs/architecture.md): a module imports from its own layer and
the layers below it, never from one above, lazy imports inside functions included."""

from __future__ import annotations

import ast
from pathlib import Path

import lunar_dqn

PACKAGE = Path(lunar_dqn.__file__).parent
# bottom up; the package's __init__ is its face, above every layer (it names the API lazily)
LAYERS = ["ground", "core", "io", "training", "jobs", "apps", "cli"]
GROUND = {"config", "errors", "version"}


def _layer(module: str) -> str | None:
    """The layer of ``lunar_dqn.<module>`` (dotted), None for the package itself."""
    head = module.split(".")[0]
    if not head:
        return None
    return "ground" if head in GROUND else head


def _imports(path: Path) -> list[tuple[int, str]]:
    """(line, module under lunar_dqn) of every import in ``path``, at any depth."""
    found = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "lunar_dqn":
            base = node.module.removeprefix("lunar_dqn").lstrip(".")
            names = [base] if base else [alias.name for alias in node.names]
            found += [(node.lineno, name) for name in names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, alias.name.removeprefix("lunar_dqn.")) for alias in node.names
                      if alias.name.startswith("lunar_dqn.")]
    return found


def test_every_module_is_in_a_layer():
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        if module != "__init__":
            assert _layer(module) in LAYERS, f"{module}: not in a layer folder (or the ground's {sorted(GROUND)})"


def test_no_module_imports_from_a_layer_above_its_own():
    upward = []
    for path in PACKAGE.rglob("*.py"):
        module = ".".join(path.relative_to(PACKAGE).with_suffix("").parts)
        if module == "__init__":
            continue
        own = LAYERS.index(_layer(module))
        for line, target in _imports(path):
            layer = _layer(target)
            if layer == "ground" or layer is None and target in ("", "__version__"):
                continue
            if layer is None or LAYERS.index(layer) > own:
                upward.append(f"{module}:{line} imports lunar_dqn.{target}")
    assert not upward, "imports that run up a layer:\n" + "\n".join(upward)


def test_the_rule_sees_an_upward_import(tmp_path: Path):
    """The check itself: a core module that imports the trainer is caught."""
    bad = tmp_path / "bad.py"
    bad.write_text("def f():\n    from lunar_dqn.training.trainer import Trainer\n")
    assert _imports(bad) == [(2, "training.trainer")]
    assert LAYERS.index(_layer("training.trainer")) > LAYERS.index(_layer("core.memory"))
