"""Scenario runs: the scenario file, the runner, its checkpoints, resume and lock, the algorithms and the
outcome metrics."""
