"""Benchmarks: run from the repository root, e.g. ``python -m bench.sim``; results go to
``bench/results/<name>.json`` and into BENCHMARKS.md by hand."""
