"""Experiments: the study pipeline, reports, benchmarks and the ``tasnsc`` command line."""
