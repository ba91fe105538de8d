"""Support code with no physics: atomic files, hashes, the JIT flags and cache guard, input
validation and schemas, first-use notices, the version. Every other part of dem_core uses it.
"""
