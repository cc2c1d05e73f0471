"""placeholder"""
from machinedsl.targets.code import CodeTarget


class HalTarget(CodeTarget):
    name = "hal"
