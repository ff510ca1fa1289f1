"""pytest plugin of the mutation runner (tests/replay/mutate.py): loads a mutated source in place
of one module. ``MASC_MUTANT`` = JSON {"module", "source", "mark"}: the module's name, the file
holding its mutated text, and a file written when the mutant is imported (so that the runner
knows the tests ran the mutant). Loaded with ``-p mutant_hook``, before any test module."""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import json
import os
import sys
from pathlib import Path
from types import ModuleType

_SPEC = json.loads(os.environ.get("MASC_MUTANT", "null"))


class _MutantLoader(importlib.abc.Loader):
    def __init__(self, source: str, mark: str) -> None:
        self.source = source
        self.mark = mark

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return None

    def exec_module(self, module: ModuleType) -> None:
        text = Path(self.source).read_text()
        # compiled under the original file name: tracebacks and __file__-relative paths hold
        code = compile(text, module.__spec__.origin or self.source, "exec")  # type: ignore[union-attr]
        Path(self.mark).write_text("loaded\n")
        exec(code, module.__dict__)


class _MutantFinder(importlib.abc.MetaPathFinder):
    def __init__(self, name: str, source: str, mark: str) -> None:
        self.name = name
        self.loader = _MutantLoader(source, mark)

    def find_spec(self, fullname, path, target=None):  # type: ignore[no-untyped-def]
        if fullname != self.name:
            return None
        original = importlib.machinery.PathFinder.find_spec(fullname, path)
        if original is None or original.origin is None:
            return None
        return importlib.util.spec_from_file_location(fullname, original.origin, loader=self.loader)


if _SPEC is not None:
    if _SPEC["module"] in sys.modules:
        raise RuntimeError(f"{_SPEC['module']} was imported before the mutant hook")
    sys.meta_path.insert(0, _MutantFinder(_SPEC["module"], _SPEC["source"], _SPEC["mark"]))
