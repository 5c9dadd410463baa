"""Adapters from other data sources to the common scene format."""
