"""Analysis of a recording: metrics, figures, the analyze_run report, replay, loop figures."""
