"""Identification of a description's parameters from bench measurements: muscles and valves."""
