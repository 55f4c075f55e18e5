"""The one controller registry: built-in names, entry points, ``module:Class``."""

from __future__ import annotations

import pytest

import deltarobot as dr
from deltarobot import control
from deltarobot.errors import InputError


def test_builtin_names_resolve_to_their_classes():
    assert control.controller_names()[:len(control.CONTROLLERS)] == control.CONTROLLERS
    assert control.controller_class("pid") is control.PID
    assert control.controller_class("computed-torque") is control.ComputedTorque
    assert control.controller_class("mpc").__name__ == "MPC"
    assert "outer" in control.option_names("computed-torque")
    assert "horizon" in control.option_names("mpc")


def test_module_class_names_resolve():
    assert control.controller_class("deltarobot.control.pid:PID") is control.PID


@pytest.mark.parametrize("name, needle", [
    ("foo", "unknown controller 'foo'; valid: pid, pd-gravity"),
    ("no_such_module_x:Law", "module 'no_such_module_x' cannot be imported"),
    ("deltarobot.control.pid:Nope", "has no 'Nope'"),
    ("deltarobot.control:CONTROLLERS", "not a class"),
    ("deltarobot.robot:DeltaRobot", "lacks name, preview, command, compute"),
])
def test_bad_names_say_what_is_valid(name, needle):
    with pytest.raises(InputError, match=needle):
        control.controller_class(name)


def test_make_names_the_bad_option():
    robot = dr.load_robot("example")
    with pytest.raises(InputError, match="controller 'pid'.*valid options: wn, kp, ki"):
        control.make("pid", robot, bogus=1)
