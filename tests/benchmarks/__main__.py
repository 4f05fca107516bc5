"""`make bench`: run every tests/benchmarks/bench_*.py module's main() in turn."""

from __future__ import annotations

import importlib
import pkgutil
import sys

import tests.benchmarks as package


def main() -> int:
    wanted = set(sys.argv[1:])
    for info in sorted(pkgutil.iter_modules(package.__path__), key=lambda m: m.name):
        if not info.name.startswith("bench_") or (wanted and info.name not in wanted):
            continue
        print(f"\n=== {info.name} ===", flush=True)
        importlib.import_module(f"tests.benchmarks.{info.name}").main()
    return 0


if __name__ == "__main__":
    sys.exit(main())
