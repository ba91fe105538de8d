"""Packings: the preparation protocol (place, compress to the target packing fraction, relax)
and the on-disk cache of prepared packings.
"""
