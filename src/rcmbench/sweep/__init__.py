"""Benchmark matrix and robustness sweeps (spec, execution, summaries)."""
