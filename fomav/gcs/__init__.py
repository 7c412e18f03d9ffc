"""Ground-station and offboard MAVLink links: endpoints (:mod:`.link`), telemetry
(:mod:`.telemetry`), protocols and dispatch (:mod:`.server`), FC wiring (:mod:`.attach`)."""
