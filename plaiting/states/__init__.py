"""Packed states shipped with jbox (``run.start_state = "<name>"``); see docs/states.md."""
