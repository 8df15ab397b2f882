"""Experiment runners behind the ``ubotorch`` command line (grasp job, reproductions, reports)."""

__all__: list = []
