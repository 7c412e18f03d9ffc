"""Shared by both sides, and kept tiny: frames, MAVLink scalings, the hot-message codec."""
