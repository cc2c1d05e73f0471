"""placeholder"""
from machinedsl.targets.code import CodeTarget


class FanucTarget(CodeTarget):
    name = "fanuc"
