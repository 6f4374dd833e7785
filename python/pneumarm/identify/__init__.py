"""Identification: fit a lab's muscles, valves and joints from its own measurements."""
