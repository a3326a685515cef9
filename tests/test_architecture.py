"""Size rules of the house style (issue 11): no module over 500 lines, no function body over 80 lines
(docstring excluded), in the package and in the studies."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
FILES = sorted([*(ROOT / "tether_ocp").rglob("*.py"), *(ROOT / "problems").glob("*.py")])
MAX_MODULE_LINES = 500
MAX_BODY_LINES = 80


def _body_lines(node: ast.FunctionDef | ast.AsyncFunctionDef) -> int:
    """Lines of a function's body, its docstring excluded (nested functions count towards their parent)."""
    body = node.body
    if body and isinstance(body[0], ast.Expr) and isinstance(getattr(body[0], "value", None), ast.Constant) \
            and isinstance(body[0].value.value, str):
        body = body[1:]
    if not body:
        return 0
    return body[-1].end_lineno - body[0].lineno + 1


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_module_size(path):
    n = len(path.read_text().splitlines())
    assert n <= MAX_MODULE_LINES, f"{path.relative_to(ROOT)} has {n} lines (> {MAX_MODULE_LINES})"


@pytest.mark.parametrize("path", FILES, ids=lambda p: str(p.relative_to(ROOT)))
def test_function_size(path):
    tree = ast.parse(path.read_text())
    long = [(node.name, node.lineno, _body_lines(node)) for node in ast.walk(tree)
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and _body_lines(node) > MAX_BODY_LINES]
    assert not long, f"{path.relative_to(ROOT)}: function bodies over {MAX_BODY_LINES} lines: {long}"
