"""CasADi Functions compiled to C once and cached on disk: a Function in, an equivalent compiled one out.

:func:`compiled` generates C for a Function and its Jacobian (CasADi code generation), compiles it with the
system's C compiler into a shared library named by a hash of the generated code, the compiler command and
the CasADi version, and loads it (``casadi.external``). The library is built once per expression and machine:
a later call (or another process of a sweep) with the same expression loads it from the cache. When no
compiler is found, or compiling fails, it returns None and the caller keeps the interpreted Function, so
nothing depends on a compiler being present.

Where: ``$TETHER_OCP_CACHE`` if set (``TETHER_OCP_CACHE=off`` disables compiling), else
``$XDG_CACHE_HOME/tether_ocp/compiled`` or ``~/.cache/tether_ocp/compiled``, else a directory under the
system's temporary directory; never the working directory. The compiler is ``$CC`` (default ``cc``).
Files are written under a temporary name and renamed, so concurrent processes never load a partial library.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

__all__: list[str] = []  # private: used by tether_ocp.simulation and tether_ocp._dopri5 (entry points: compiled, library)

_FLAGS = ("-O1", "-shared", "-fPIC")
_LOADED: dict[str, object] = {}  # this process's loaded libraries (a casadi.external or a ctypes.CDLL), by key
_FAILED: set[str] = set()  # keys whose compilation failed in this process (not retried)
_SEEN: dict[str, str] = {}  # a hash of each Function this process compiled (serialized, compiler, cache) -> its key


def cache_dir() -> Path | None:
    """The cache directory (created), or None when compiling is switched off by ``TETHER_OCP_CACHE=off``."""
    env = os.environ.get("TETHER_OCP_CACHE", "").strip()
    if env.lower() in ("off", "0", "none", "false"):
        return None
    candidates = [Path(env)] if env else []
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    candidates += [Path(base) / "tether_ocp" / "compiled",
                   Path(tempfile.gettempdir()) / f"tether_ocp-{os.getuid() if hasattr(os, 'getuid') else 'user'}"]
    for d in candidates:
        try:
            d.mkdir(parents=True, exist_ok=True)
        except OSError:
            continue
        if os.access(d, os.W_OK):
            return d
    return None


def compiler() -> str | None:
    """The C compiler's path (``$CC`` or ``cc``), or None when there is none."""
    return shutil.which(os.environ.get("CC", "cc"))


def compiled(f: ca.Function) -> ca.Function | None:
    """`f` (an SX Function of numeric inputs) compiled to C with its Jacobian, loaded from the cache or built into
    it; None when there is no compiler or cache directory, or when compiling fails (the caller keeps `f`)."""
    def code_of(f):
        gen = ca.CodeGenerator(f"{f.name()}.c", {"with_header": False})
        gen.add(f)
        gen.add(f.jacobian())  # loaded by casadi.external as the Jacobian of `name` (its "jac_" + name symbol)
        return gen.dump()

    return library(f, f.name(), code_of, lambda lib: ca.external(f.name(), str(lib)))


def library(f: ca.Function, prefix: str, code_of, load):
    """The C code ``code_of(f)`` built into ``<cache>/<prefix>_<key>.so`` (key: a hash of the code, the compiler
    command and the CasADi version; an existing library is reused) and loaded by ``load(path)``; remembered in
    this process, failures too. None without a compiler or cache directory, or when building or loading fails.
    :func:`compiled` and :mod:`tether_ocp._dopri5` use it."""
    cc, where = compiler(), cache_dir()
    if cc is None or where is None:
        return None
    # this process has seen the same Function before: its key without generating the code again (the serialized
    # Function takes 0.5 ms, the code and its Jacobian 8 ms: a fifth of a two-orbit simulation at n = 1)
    seen = hashlib.sha256("\n".join([prefix, f.serialize(), cc, str(where)]).encode()).hexdigest()
    key = _SEEN.get(seen)
    if key in _LOADED:
        return _LOADED[key]
    if key in _FAILED:
        return None
    code = code_of(f)
    key = _SEEN[seen] = hashlib.sha256("\n".join([code, cc, *_FLAGS, ca.__version__]).encode()).hexdigest()[:24]
    if key in _LOADED:
        return _LOADED[key]
    if key in _FAILED:
        return None
    lib = where / f"{prefix}_{key}.so"
    if not lib.exists() and not _build(code, lib, cc):
        _FAILED.add(key)
        return None
    try:
        out = load(lib)
    except (RuntimeError, OSError):
        _FAILED.add(key)
        return None
    _LOADED[key] = out
    return out


def _build(code: str, lib: Path, cc: str) -> bool:
    """Compile `code` into `lib` (through temporary files in its directory, renamed at the end); True on success."""
    fd, src = tempfile.mkstemp(suffix=".c", dir=lib.parent)
    tmp_lib = src[:-2] + ".so"
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(code)
        done = subprocess.run([cc, *_FLAGS, src, "-o", tmp_lib, "-lm"], capture_output=True, timeout=600)
        if done.returncode != 0:
            return False
        os.rename(tmp_lib, lib)  # atomic: another process sees the whole library or none
        return True
    except (OSError, subprocess.SubprocessError):
        return False
    finally:
        for p in (src, tmp_lib):
            try:
                os.unlink(p)
            except OSError:
                pass
