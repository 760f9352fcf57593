"""The vehicle's parameter table, in three parts: what a parameter is (:mod:`.spec`), the
controllers' gains (:mod:`.gains`) and the vehicle's own settings (:mod:`.vehicle`).

:mod:`hexlink.params` joins them into :data:`hexlink.params.PARAM_SPECS` in the order that
fixes every parameter's index: the papers' gains, the vehicle's settings, the baselines'
gains (served only while their controller flies, so they come last).
"""
