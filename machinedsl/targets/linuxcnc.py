"""placeholder"""
from machinedsl.targets.code import CodeTarget


class LinuxCNCTarget(CodeTarget):
    name = "linuxcnc"
