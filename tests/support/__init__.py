"""Helpers shared by the tests and the benchmarks: analytic shapes (`shapes`), the shared
models (`meshes`) and hypothesis strategies (`strategies`). Imported as `tests.support` from
the repository's root (pytest does so itself; benchmarks run as ``python -m benchmarks.NAME``)."""
