"""Missions: items (:mod:`.plan`) and the MAVLink mission protocol (:mod:`.protocol`)."""
