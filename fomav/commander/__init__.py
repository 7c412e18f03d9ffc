"""The commander: the vehicle's state machine (:mod:`.commander`: arming, PX4 modes
(:mod:`.modes`), smooth references for takeoff/land/goto/RTL (:mod:`.trajectory`)); the
MAV_CMD decoding (:mod:`.commands`); its parts, which see it through :mod:`.port`: mission
execution (:mod:`.mission`), offboard setpoints (:mod:`.offboard`), the GCS-link and
geofence failsafes (:mod:`.failsafe`)."""
