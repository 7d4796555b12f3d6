"""The Python–C contract of the native core: the ctypes mirrors and the enumerations the binding
assumes are checked against the library's own table (``neurofmu_contract.c``) at load."""

from __future__ import annotations

import ctypes

import pytest

from fmu_controller import native_core
from fmu_controller.controller_config import Compensator


@pytest.fixture(scope="module")
def library() -> ctypes.CDLL:
    return native_core.load_library()


def test_the_mirrors_agree_with_the_core(library: ctypes.CDLL):
    native_core.check_contract(library)  # raises on any difference


def _design_with(fields: list[tuple[str, type]]) -> dict[str, type[ctypes.Structure]]:
    mirror = type("Design", (ctypes.Structure,), {"_fields_": tuple(fields)})
    return {**native_core.MIRRORED_STRUCTS, "neurofmu_design": mirror}


def test_a_reordered_field_is_refused(library: ctypes.CDLL):
    fields = list(native_core.MIRRORED_STRUCTS["neurofmu_design"]._fields_)
    names = [name for name, _ in fields]
    first, second = names.index("kp"), names.index("kd")  # two pointers: the size is unchanged
    fields[first], fields[second] = fields[second], fields[first]
    with pytest.raises(
        native_core.NativeCoreError, match=r"neurofmu_design\.kd is \d+ in the core"
    ):
        native_core.check_contract(library, structs=_design_with(fields))


def test_a_missing_field_is_refused(library: ctypes.CDLL):
    fields = [f for f in native_core.MIRRORED_STRUCTS["neurofmu_design"]._fields_]
    fields.pop()  # torque_limit, the last field
    with pytest.raises(native_core.NativeCoreError, match="contract mismatch"):
        native_core.check_contract(library, structs=_design_with(fields))


def test_a_changed_enumeration_value_is_refused(library: ctypes.CDLL):
    constants = {f"NEUROFMU_COMP_{c.name}": int(c) for c in Compensator}
    constants["NEUROFMU_COMP_SLIDING"] = 4
    with pytest.raises(native_core.NativeCoreError, match="NEUROFMU_COMP_SLIDING is 3 in the core"):
        native_core.check_contract(library, constants=constants)
