"""The engines that solve a problem into a plan: exact (Miele), collocation, and the fastest ride."""

from optivelo.engines.dispatch import METHODS, solve

__all__ = ["METHODS", "solve"]
