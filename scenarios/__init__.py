"""Declarative scenario files (TOML) and their typed, validated spec."""
