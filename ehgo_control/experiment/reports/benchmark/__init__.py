"""The benchmark (`scripts/benchmark`, `python -m ehgo_control.experiment.reports.benchmark`), in parts."""
