"""The studies and benchmarks a user runs, each a module: ``python -m experiments.speed``
(from the repository root; docs/experiments.md lists them). Not part of the wheel."""
