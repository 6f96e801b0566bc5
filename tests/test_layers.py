"""The package's layers import only downward, and only the CLI reaches the pipelines.

Layers, from the bottom up: kernels (numba, no files); model and analysis; config; run;
report; inspection; cli. ``pipelines/`` declares the stages on top of the run layer and is
used by the CLI alone: a thin top layer, short, that never reaches back into the CLI. Every
import counts, also those inside functions.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "sins_cli"
RANK = {"kernels": 0, "model": 1, "analysis": 1, "config": 2, "run": 3, "report": 4, "inspection": 5, "cli": 6}
MAX_LINES = 450


def _layer(module: str) -> str | None:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[0] == "sins_cli" else None


def _imports(path: Path) -> set[str]:
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level > 0:
            raise AssertionError(f"{path.relative_to(ROOT)}: relative import; the layers read better absolute")
    return out


MODULES = sorted(p for p in PACKAGE.rglob("*.py"))


def _name(path: Path) -> str:
    return ".".join(path.relative_to(ROOT).with_suffix("").parts)


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_each_layer_imports_only_downward(path):
    me = _layer(_name(path))
    if me is None or me not in RANK:
        assert path.parent == PACKAGE and path.name == "__init__.py", f"{_name(path)} is outside every layer"
        return
    for imp in _imports(path):
        if imp.split(".")[0] == "pipelines":
            assert me == "cli", f"{_name(path)} imports {imp}: only the CLI uses the pipelines"
        other = _layer(imp)
        if other is not None and other in RANK:
            assert RANK[other] <= RANK[me], f"{_name(path)} ({me}) imports {imp} ({other}), a layer above it"


@pytest.mark.parametrize("path", MODULES, ids=_name)
def test_no_module_is_too_long_to_read(path):
    assert len(path.read_text().splitlines()) <= MAX_LINES


PIPELINES = sorted((ROOT / "pipelines").glob("*.py"))


@pytest.mark.parametrize("path", PIPELINES, ids=_name)
def test_each_pipeline_is_a_thin_top_layer(path):
    """A stage's orchestration only: as short as any module, and it uses the package, never the CLI
    (the CLI calls the pipelines; the one-line errors and exit codes are the CLI's)."""
    assert len(path.read_text().splitlines()) <= MAX_LINES, f"{_name(path)}: more than {MAX_LINES} lines"
    for imp in _imports(path):
        assert _layer(imp) != "cli", f"{_name(path)} imports {imp}: only the CLI is above the pipelines"


def test_no_private_api_of_hydra_or_typer():
    for path in [*MODULES, *sorted((ROOT / "pipelines").glob("*.py"))]:
        text = path.read_text()
        for private in ("hydra._internal", "typer._click"):
            assert private not in text, f"{path.relative_to(ROOT)} uses {private}"


def test_the_layers_exist():
    assert {p.name for p in PACKAGE.iterdir() if (p / "__init__.py").is_file()} >= set(RANK)
