"""Our own driving testbed: a straight road, a point-mass ego, scripted road users (the battery).

The battery (``tests/test_battery.py``, ``tests/test_crossing.py``, ``scripts/battery.py``)
tests the shield the way the field tests a safety layer (after Euro NCAP's AEB car-to-car rear
protocol, plus stop-and-go, no-threat passes and crossings), on an env the project writes
itself, so every number can be checked against hand-computed kinematics.

Modules, by concern: :mod:`~envs.testbed.profiles` (road users' speed over time),
:mod:`~envs.testbed.cases` (``Actor``, ``BatteryCase``, ``Group``),
:mod:`~envs.testbed.catalogue` (the Euro NCAP-like cases, ``battery_cases``, ``CASES``),
:mod:`~envs.testbed.geometry` (boxes), :mod:`~envs.testbed.actions` (the action sets),
:mod:`~envs.testbed.env` (``TestbedEnv``), :mod:`~envs.testbed.provider` (scene provider and
action adapter), :mod:`~envs.testbed.policies` (scripted drivers) and
:mod:`~envs.testbed.runner` (``run_case``, ``reference_avoidable``).
"""

from envs.testbed.actions import ActionSet
from envs.testbed.cases import Actor, BatteryCase, Group
from envs.testbed.catalogue import CASES, battery_cases
from envs.testbed.env import TestbedEnv
from envs.testbed.policies import PolicyKind
from envs.testbed.profiles import SpeedProfile
from envs.testbed.provider import testbed_actions, testbed_scene
from envs.testbed.runner import CaseResult, make_shielded, reference_avoidable, run_case

__all__ = [
    "CASES",
    "ActionSet",
    "Actor",
    "BatteryCase",
    "CaseResult",
    "Group",
    "PolicyKind",
    "SpeedProfile",
    "TestbedEnv",
    "battery_cases",
    "make_shielded",
    "reference_avoidable",
    "run_case",
    "testbed_actions",
    "testbed_scene",
]
