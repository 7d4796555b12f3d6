"""The parameter rules are written once: ``fmu_controller.variables.PARAMETER_RULES``.

The pythonfmu facade applies the table before it builds the configuration; the C FMU's checks
are generated from it (``NV_RULES`` in its shipped ``native_variables.h``). So the same bad
value gets the same verdict and the same message from both controller FMUs.
"""

from __future__ import annotations

import math
import re
import zipfile

import pytest
from controller_fmu_harness import Unpacked, controller, open_loop_inputs

from fmu_controller.variables import PARAMETER_RULES

ERROR = 3  # fmi2Error

BAD = [
    {"mode": 7},
    {"compensator": 9},
    {"level": 2},
    {"inverse_method": 3},
    {"substeps": 0},
    {"substeps": 20000},
    {"act_a[2]": -1.0},
    {"act_c[1]": math.inf},
    {"W1_0[1,2]": math.nan},
    {"input_bound[2]": -3.0},
    {"torque_limit[1]": math.nan},
    {"boundary_layer": -0.1},
    {"difference_interval": math.inf},
    {"inverse_threshold": 0.0},
]


def _refusal(unpacked: Unpacked, parameters: dict) -> str:
    with controller(unpacked) as c:
        assert c.initialize(parameters, open_loop_inputs(0.0)) == ERROR
        return c.errors()[-1]


@pytest.mark.parametrize("parameters", BAD, ids=lambda p: next(iter(p)))
def test_both_fmus_refuse_a_broken_rule_with_the_same_message(
    unpacked: Unpacked, unpacked_native: Unpacked, parameters: dict
):
    python_message = _refusal(unpacked, parameters)
    native_message = _refusal(unpacked_native, parameters)
    assert python_message == native_message
    group = re.sub(r"\[.*", "", next(iter(parameters)))
    assert python_message.startswith(f"invalid parameter {group}: ")


def test_the_first_broken_rule_in_table_order_is_the_one_named(unpacked, unpacked_native):
    both = {"boundary_layer": -1.0, "compensator": 9}  # compensator comes first in the table
    messages = {_refusal(u, both) for u in (unpacked, unpacked_native)}
    assert len(messages) == 1
    assert "compensator" in messages.pop()


def test_the_c_fmus_checks_are_generated_from_the_table(native_fmu):
    with zipfile.ZipFile(native_fmu) as archive:
        header = archive.read("sources/native_variables.h").decode()
    rows = re.findall(r'^\s*\{"(\w+)", \d+u, \d+u, NV_RULE_(\w+),', header, re.MULTILINE)
    assert rows == [(name, rule.kind.upper()) for name, rule in PARAMETER_RULES.items()]
