"""Measurements on a simulation: contact forces and near-intruder observables, how a run ends
(the jam detector) and the minimum model's natural frequency omega_0.
"""
