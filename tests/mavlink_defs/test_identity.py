import pytest

from modpilot.mavlink_defs.identity import INSTANCES, InstanceError, ports


def test_no_port_of_any_role_of_any_instance_equals_another():
    every = [(n, role, port) for n in INSTANCES for role, port in ports(n)._asdict().items()]
    assert len(every) == 300
    assert len({port for _, _, port in every}) == 300
    assert ports(0) == (14550, 14540, 7447)  # the conventional ports of instance 0
    assert all(1024 < port < 65536 for _, _, port in every)


@pytest.mark.parametrize("bad", [-1, 100, 4000, 1.5, True, "1"])
def test_an_instance_outside_0_99_is_refused_once_here(bad):
    with pytest.raises(InstanceError, match="0..99"):
        ports(bad)
