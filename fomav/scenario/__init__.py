"""Scenarios: loading, references, the in-process loop, metrics."""
