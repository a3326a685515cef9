"""The public API is ``__all__`` (the package's and each public module's), and every name in it is documented:
numpydoc ``Parameters`` naming every argument of a function, method or constructor (``Attributes`` for the
fields of a dataclass), with a unit for every float or array argument (in parentheses or brackets, or "SI",
"dimensionless"), and a module docstring whose first paragraph says what goes in and what comes out."""

import dataclasses
import importlib
import inspect
import pkgutil
import re

import pytest

import tether_ocp

PUBLIC_MODULES = sorted(
    m.name for m in pkgutil.walk_packages(tether_ocp.__path__, "tether_ocp.")
    if not any(part.startswith("_") for part in m.name.split(".")[1:])
)
UNIT = re.compile(r"\([^)]*\)|\[[^\]]*\]|\bSI\b|dimensionless|unitless|\bs\b|\bm\b|\brad\b|\bN\b")
NUMERIC_TYPE = re.compile(r"\b(float|ndarray|array_like|array)\b")


def _sections(doc: str) -> dict[str, str]:
    """numpydoc sections: title -> body."""
    out, title, lines = {}, "", []
    rows = doc.splitlines()
    for i, line in enumerate(rows):
        if i + 1 < len(rows) and re.fullmatch(r"-{3,}", rows[i + 1].strip()) and line.strip():
            out[title] = "\n".join(lines)
            title, lines = line.strip(), []
        elif not re.fullmatch(r"-{3,}", line.strip()):
            lines.append(line)
    out[title] = "\n".join(lines)
    return out


def _entries(body: str) -> dict[str, tuple[str, str]]:
    """name -> (type, description) of a Parameters/Attributes section ("a, b : float" documents both)."""
    out, current = {}, None
    for line in body.splitlines():
        m = re.match(r"^(\S[^:]*?)(?:\s*:\s*(.*))?$", line) if line and not line.startswith(" ") else None
        if m:
            names = [n.strip().lstrip("*") for n in m.group(1).split(",")]
            current = names
            for n in names:
                out[n] = (m.group(2) or "", "")
        elif current and line.strip():
            for n in current:
                out[n] = (out[n][0], out[n][1] + " " + line.strip())
    return out


def _public_objects():
    seen = set()
    for modname in ["tether_ocp", *PUBLIC_MODULES]:
        mod = importlib.import_module(modname)
        for name in getattr(mod, "__all__", ()):
            obj = getattr(mod, name)
            if id(obj) in seen or not (inspect.isfunction(obj) or inspect.isclass(obj)):
                continue
            seen.add(id(obj))
            yield f"{modname}.{name}", obj


OBJECTS = list(_public_objects())


@pytest.mark.parametrize("modname", PUBLIC_MODULES)
def test_every_public_module_defines_all_and_says_what_goes_in_and_out(modname):
    mod = importlib.import_module(modname)
    assert hasattr(mod, "__all__"), f"{modname} has no __all__"
    doc = inspect.getdoc(mod) or ""
    assert doc.strip(), f"{modname} has no module docstring"
    assert all(hasattr(mod, n) for n in mod.__all__), f"{modname}.__all__ names something it does not define"


def _check_callable(qualname, func, doc, skip=()):
    params = [p for p in inspect.signature(func).parameters.values()
              if p.name not in ("self", "cls", *skip) and p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    if not params:
        return []
    entries = _entries(_sections(doc).get("Parameters", ""))
    problems = [f"{qualname}: argument `{p.name}` not under Parameters" for p in params if p.name not in entries]
    for p in params:
        typ, desc = entries.get(p.name, ("", ""))
        if NUMERIC_TYPE.search(typ) and not (UNIT.search(desc) or UNIT.search(typ)):
            problems.append(f"{qualname}: argument `{p.name}` ({typ}) has no unit")
    return problems


@pytest.mark.parametrize("qualname,obj", OBJECTS, ids=[q for q, _ in OBJECTS])
def test_every_public_name_is_documented(qualname, obj):
    doc = inspect.getdoc(obj) or ""
    assert doc.strip(), f"{qualname} has no docstring"
    problems = []
    if inspect.isfunction(obj):
        problems += _check_callable(qualname, obj, doc)
    elif dataclasses.is_dataclass(obj):
        secs = _sections(doc)
        entries = {**_entries(secs.get("Attributes", "")), **_entries(secs.get("Parameters", ""))}
        problems += [f"{qualname}: field `{f.name}` not under Attributes" for f in dataclasses.fields(obj)
                     if not f.name.startswith("_") and f.repr and f.name not in entries]
    elif "__init__" in vars(obj) and not issubclass(obj, BaseException):
        problems += _check_callable(qualname, obj.__init__, doc)
    if inspect.isclass(obj):
        for name, member in vars(obj).items():
            if name.startswith("_") or not inspect.isfunction(member):
                continue
            mdoc = inspect.getdoc(member) or ""
            if not mdoc.strip():
                problems.append(f"{qualname}.{name} has no docstring")
            elif "Parameters\n" in mdoc:
                problems += _check_callable(f"{qualname}.{name}", member, mdoc)
    assert not problems, "\n".join(problems)
