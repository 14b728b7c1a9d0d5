"""Experiments: the runner, the results matrix, batch mode and sweeps, Theorem 1's recovery, benchmarks."""
