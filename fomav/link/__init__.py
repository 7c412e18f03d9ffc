"""The flight controller's MAVLink UDP endpoints (the sim link now; GCS links later)."""
