"""Seeing the arm: videos of recorded runs and the live Foxglove server."""
