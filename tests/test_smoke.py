from conftest import MACHINES, SHIPPED

from machinedsl import load_machine
from machinedsl.cli import main


def test_every_shipped_machine_passes_check(capsys):
    assert set(SHIPPED) >= {"vmc3", "b2k3032_grinder", "kr5", "ca_head5", "trt_gear5"}
    for name in SHIPPED:
        assert main(["check", str(MACHINES / f"{name}.machine")]) == 0, name
        assert load_machine(MACHINES / f"{name}.machine").name == name
    assert "OK: no problems found." in capsys.readouterr().out
