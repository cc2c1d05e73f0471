"""Compensation in practice: corrected commands, rewritten G-code, ISO 230-2 statistics, sensitivity.

Controller tables live in ``machinedsl.targets.tables*`` (target plugins); they use the helpers here.
"""
