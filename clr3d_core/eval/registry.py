"""The registry of benchmarks run by ``clr3d bench NAME``.

A benchmark is a :class:`Benchmark` registered with :func:`register` in the module where it is
defined; the modules are listed in :data:`BENCHMARK_MODULES` and imported when the command line
is built, so registering a new one is one line here plus the ``register`` call beside its code.
Benchmark modules must import cheaply (heavy imports inside ``run``).
"""

from __future__ import annotations

import argparse
import importlib
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

# Modules that define benchmarks (each calls ``register`` at import time).
BENCHMARK_MODULES = (
    "clr3d_core.eval.fit_bench",
    "clr3d_core.eval.poses_bench",
    "clr3d_core.eval.segment_bench",
    "clr3d_core.eval.ground_bench",
    "clr3d_core.render.bench",
)


@dataclass(frozen=True)
class Benchmark:
    """One benchmark: ``run(args)`` returns a JSON-serialisable dict of figures, ``describe``
    turns it into text."""

    name: str
    help: str
    add_arguments: Callable[[argparse.ArgumentParser], None]
    run: Callable[[argparse.Namespace], dict[str, Any]]
    describe: Callable[[dict[str, Any]], str] | None = None


_BENCHMARKS: dict[str, Benchmark] = {}


def register(bench: Benchmark) -> Benchmark:
    """Add ``bench`` to the registry (a second benchmark of the same name is an error)."""
    if bench.name in _BENCHMARKS and _BENCHMARKS[bench.name] is not bench:
        raise ValueError(f"benchmark {bench.name!r} is registered twice")
    _BENCHMARKS[bench.name] = bench
    return bench


def benchmarks() -> dict[str, Benchmark]:
    """All benchmarks by name (importing :data:`BENCHMARK_MODULES` first)."""
    for module in BENCHMARK_MODULES:
        importlib.import_module(module)
    return dict(_BENCHMARKS)
