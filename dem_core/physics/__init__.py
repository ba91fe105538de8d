"""The physics terms of the model (docs/model.md), one function each, as pure functions of numbers:
the contact law (:mod:`.contact`), the walls, the basal friction rules, the drive and the
neighbour list. The engine calls them in the order of a LIGGGHTS step.
"""
