"""Experiment tooling: recording, metrics, figures, replay and the experiment runner."""
