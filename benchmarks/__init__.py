"""Benchmarks of the toolkit: solver comparison, the BHM projection cost and the control-loop budget.

Each has a ``cosam bench`` subcommand (:mod:`benchmarks.cli`); results and how to
regenerate them are in docs/benchmarks.md.
"""
