"""``cri-shield falsify``: search a declared scenario space for the shield's failures (issue 17).

Modules: :mod:`~agents.falsify.space` (targets, parameter spaces, the battery case of a point),
:mod:`~agents.falsify.episode` (one episode, its robustness and the feasibility oracle),
:mod:`~agents.falsify.search` (the Optuna search and its resumable run folder),
:mod:`~agents.falsify.counterexample` (reproducible YAML, replay, figure) and
:mod:`~agents.falsify.report` (failures per 100 evaluations, falsifier against random sampling).
"""
