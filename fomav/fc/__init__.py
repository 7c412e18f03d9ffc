"""The flight-controller process (``fomav fc``): sim link, estimator, ControlStack, clock."""
