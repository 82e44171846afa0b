"""Which build of the cores runs: their compiled modules or their Python source.

The wheel compiles the simulator's and the planner's hot modules with mypyc
(cmake/CMakeLists.txt, ``FC_NATIVE_MODULES``) and installs each extension
module next to the ``.py`` it was compiled from; both behave the same, run
for run (tests/test_native.py). A package with compiled modules calls
:func:`choose` first thing in its ``__init__``, before any of them loads:

- with ``FC_ESC_PURE`` set (to anything but ``0`` or empty) in the
  environment, its modules load from source, compiled or not;
- otherwise the compiled modules load; should they fail to (a shared
  library built for another interpreter, a file missing), the package
  loads from source instead and says so once, on stderr.

:data:`BUILDS` records what each package loaded: ``compiled``, ``pure``
(asked for, or nothing compiled) or ``pure (fallback: <why>)``.

A pure-Python install (``FC_ESC_PURE=1`` at build time, docs/simulator.md
"Speed") has no compiled module at all, and :func:`choose` does nothing.
:func:`built_compiled` says which modules the build was asked to compile
(``build.json``, written by the build), so a test can tell a build that
failed to compile them from one asked not to.

Two rules keep the source compilable and both builds alike:

- a class whose instances a checkpoint pickles carries
  ``@mypyc_attr("serializable", "allow_interpreted_subclasses")``: a
  compiled class is otherwise made only through its ``__init__``, which
  unpickling does not call (with ``serializable`` alone, mypyc 2.4 also
  skips ``__init__`` when interpreted code constructs one);
- the types others construct (the digout contract, ``fc_digout.plan``;
  ``SimConfig`` and the scenario events, ``fc_sim_node.config``) stay
  Python in both builds: a compiled class checks its fields' types at
  construction (a TypeError where the planner answers BAD_REQUEST, or
  ``SimConfig`` names the field) and keeps no field defaults on the class.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
from collections.abc import Sequence
from pathlib import Path

PURE_ENV = "FC_ESC_PURE"
"""Environment variable that makes every package load its Python source."""

BUILDS: dict[str, str] = {}
"""Package name -> what it loaded (module docstring)."""

_warned = False  # the fallback's warning was printed


def pure_requested() -> bool:
    """True when ``FC_ESC_PURE`` asks for the Python source."""
    return os.environ.get(PURE_ENV, "").strip() not in ("", "0")


def built_compiled() -> list[str]:
    """Modules the build compiled, as dotted names (none for a pure build or a source checkout)."""
    try:
        doc = json.loads(Path(__file__).with_name("build.json").read_text())
    except FileNotFoundError:
        return []
    return sorted(p.removesuffix(".py").replace("/", ".") for p in doc["compiled"])


def compiled_modules(directory: str | Path) -> list[str]:
    """Names of the modules in ``directory`` that have both an extension module and their ``.py``."""
    directory = Path(directory)
    names = []
    for suffix in importlib.machinery.EXTENSION_SUFFIXES:
        for ext in directory.glob(f"*{suffix}"):
            name = ext.name[: -len(suffix)]
            if (directory / f"{name}.py").is_file():
                names.append(name)
    return sorted(set(names))


class _SourceFinder(importlib.abc.MetaPathFinder):
    """Finds ``package.<name>`` for ``names`` as their ``.py`` in ``directory``."""

    def __init__(self, package: str, directory: Path, names: Sequence[str]):
        self.package, self.directory, self.names = package, directory, frozenset(names)

    def find_spec(self, fullname, path=None, target=None):
        package, _, name = fullname.rpartition(".")
        if package != self.package or name not in self.names:
            return None
        return importlib.util.spec_from_file_location(fullname, self.directory / f"{name}.py")


def choose(package: str, path: Sequence[str]) -> str:
    """Load ``package``'s modules compiled or from source (module docstring);
    ``path`` is the package's ``__path__``. Every compiled module is loaded
    here, so that one that fails (or one the build compiled and the install
    lacks) makes the whole package run its source. Returns what it chose
    (as in :data:`BUILDS`)."""
    global _warned
    directory = Path(path[0])
    names = compiled_modules(directory)
    expected = [m.rpartition(".")[2] for m in built_compiled() if m.rpartition(".")[0] == package]
    missing = sorted(set(expected) - set(names))
    build, why = "pure", ""  # why: why the compiled modules, asked for, are not used
    if not pure_requested() and (names or expected):
        if missing:
            why = f"no compiled {', '.join(missing)} for this interpreter"
        else:
            try:
                for name in names:
                    importlib.import_module(f"{package}.{name}")
            except ImportError as err:
                for loaded in [m for m in sys.modules if m.startswith(f"{package}.")]:
                    del sys.modules[loaded]
                why = str(err)
        build = f"pure (fallback: {why})" if why else "compiled"
    if why and not _warned:
        _warned = True
        print(f"fc-esc: warning: the compiled cores do not load ({why}); running their Python source, "
              "which gives the same runs, slower", file=sys.stderr, flush=True)
    if build != "compiled" and names:
        sys.meta_path.insert(0, _SourceFinder(package, directory, names))
    BUILDS[package] = build
    return build
