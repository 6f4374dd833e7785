"""Experiments of the paper, each writing machine-readable results beside its figures."""
