"""Caputo fractional operators, online, O(1) work and memory per step."""
