"""Curbside frames and plane geometry: the affine, contravariant map of each corner
(:class:`~tasnsc.curbside.frame.CurbsideFrame`) and the line and polygon helpers.

Imports: numpy only (the bottom of the library).
"""
