"""Sources of small pythonfmu FMUs for the validator's tests: one sound, four broken on purpose.

All are a mass on a spring and damper driven by an input force, m·ẍ = f − k·x − c·ẋ, with
m = 1 kg, integrated by fixed-step RK4 inside ``do_step``; the outputs are x, ẋ and the
mechanical energy. Each variant gets its own module and class name (= model identifier),
because all pythonfmu FMUs loaded in one process share one module cache.

Defects:

``None``
    sound: units, start values, dependencies, default experiment, exact state save/restore and
    serialisation, non-finite inputs rejected with ``fmi2Error`` (``do_step`` returns False).
``"state_liar"``
    claims ``canGetAndSetFMUstate`` and ``canSerializeFMUstate`` but saves and restores nothing.
``"nan_output"``
    the energy output becomes NaN after 0.1 s.
``"missing_unit"``
    the damping parameter has no unit (and no description saying it is dimensionless).
``"segfault"``
    the process kills itself with SIGSEGV in ``do_step`` at t ≥ 0.05 s.

Not in :data:`DEFECTS` (each is only run through the checks it concerns):

``"hang"``
    ``do_step`` sleeps for an hour at t ≥ 0.05 s.
``"default_state"``
    keeps pythonfmu's default state handling, which saves only the registered variables: the
    outputs x and ẋ are read through getters from internal attributes that it never restores.
``"raises_on_nan"``
    ``do_step`` raises on a non-finite force, which pythonfmu turns into ``fmi2Fatal``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

DEFECTS = (None, "state_liar", "nan_output", "missing_unit", "segfault")

UNITS = {
    "force": "N",
    "stiffness": "N/m",
    "damping": "N.s/m",
    "position": "m",
    "velocity": "m/s",
    "energy": "J",
}
# SI base-unit exponents of each unit (kg, m, s)
_BASE = {
    "N": {"kg": "1", "m": "1", "s": "-2"},
    "N/m": {"kg": "1", "s": "-2"},
    "N.s/m": {"kg": "1", "s": "-1"},
    "m": {"m": "1"},
    "m/s": {"m": "1", "s": "-1"},
    "J": {"kg": "1", "m": "2", "s": "-2"},
}

_TEMPLATE = '''
"""Test FMU {class_name}: spring-mass-damper, defect = {defect!r}."""

import math
import os
import signal
import time

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from pythonfmu.default_experiment import DefaultExperiment
from pythonfmu.enums import Fmi2Status

DEFECT = {defect!r}


class {class_name}(Fmi2Slave):
    """m x'' = force - stiffness x - damping x', m = 1 kg."""

    default_experiment = DefaultExperiment(start_time=0.0, stop_time=2.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.force = 1.0
        self.stiffness = 4.0
        self.damping = 0.5
        self._x = 0.2
        self._v = 0.0
        self._t = 0.0
        param = dict(causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
        out = dict(causality=Fmi2Causality.output, initial=Fmi2Initial.exact)
        self.register_variable(Real("force", causality=Fmi2Causality.input,
                                    description="force on the mass"))
        self.register_variable(Real("stiffness", description="spring constant", **param))
        self.register_variable(Real("damping", description="damping coefficient", **param))
        self.register_variable(Real("position", getter=lambda: self._x, **out))
        self.register_variable(Real("velocity", getter=lambda: self._v, **out))
        self.register_variable(Real("energy", getter=self._energy, **out))

    def _energy(self):
        if DEFECT == "nan_output" and self._t > 0.1:
            return math.nan
        return 0.5 * self._v * self._v + 0.5 * self.stiffness * self._x * self._x

    def _rhs(self, x, v):
        return v, self.force - self.stiffness * x - self.damping * v

    def do_step(self, current_time, step_size):
        if DEFECT == "segfault" and current_time >= 0.05:
            os.kill(os.getpid(), signal.SIGSEGV)
        if DEFECT == "hang" and current_time >= 0.05:
            time.sleep(3600.0)
        if DEFECT == "raises_on_nan" and not math.isfinite(self.force):
            raise ValueError(f"force={{self.force}} is not finite")
        if not math.isfinite(self.force):
            self.log(f"force={{self.force}} is not finite", Fmi2Status.error)
            return False
        n = 4
        h = step_size / n
        x, v = self._x, self._v
        for _ in range(n):
            k1x, k1v = self._rhs(x, v)
            k2x, k2v = self._rhs(x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = self._rhs(x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = self._rhs(x + h * k3x, v + h * k3v)
            x += h / 6.0 * (k1x + 2.0 * k2x + 2.0 * k3x + k4x)
            v += h / 6.0 * (k1v + 2.0 * k2v + 2.0 * k3v + k4v)
        self._x, self._v = x, v
        self._t = current_time + step_size
        return True

    def _get_fmu_state(self):
        if DEFECT == "default_state":
            return super()._get_fmu_state()
        if DEFECT == "state_liar":
            return {{}}
        return {{"x": self._x, "v": self._v, "t": self._t, "force": self.force,
                 "stiffness": self.stiffness, "damping": self.damping}}

    def _set_fmu_state(self, state):
        if DEFECT == "default_state":
            return super()._set_fmu_state(state)
        if DEFECT == "state_liar":
            return
        self._x, self._v, self._t = state["x"], state["v"], state["t"]
        self.force, self.stiffness, self.damping = (
            state["force"], state["stiffness"], state["damping"])
'''


def class_name(defect: str | None) -> str:
    """Unique model identifier of a variant, e.g. ``VtSpringStateLiar``."""
    suffix = "".join(part.capitalize() for part in (defect or "sound").split("_"))
    return f"VtSpring{suffix}"


def _complete_description(fmu: Path, skip: set[str]) -> None:
    """Give every Real of ``UNITS`` (except ``skip``) its unit, add ``<UnitDefinitions>``, and
    declare that no output depends directly on the force (pythonfmu writes no
    ``dependencies``, which means each output depends on every input)."""
    with zipfile.ZipFile(fmu) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    root = ET.fromstring(entries["modelDescription.xml"])
    used = set()
    for variable in root.iter("ScalarVariable"):
        name = variable.get("name")
        real = variable.find("Real")
        if real is not None and name in UNITS and name not in skip:
            real.set("unit", UNITS[name])
            used.add(UNITS[name])
    definitions = ET.Element("UnitDefinitions")
    for unit in sorted(used):
        ET.SubElement(ET.SubElement(definitions, "Unit", name=unit), "BaseUnit", _BASE[unit])
    index = list(root).index(root.find("CoSimulation")) + 1
    root.insert(index, definitions)
    for unknown in root.iterfind("ModelStructure/Outputs/Unknown"):
        unknown.set("dependencies", "")
    entries["modelDescription.xml"] = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in entries.items():
            archive.writestr(name, data)


def build(defect: str | None, folder: Path) -> Path:
    """Build the variant with ``defect`` into ``folder`` and return the FMU's path."""
    from pythonfmu.builder import FmuBuilder

    name = class_name(defect)
    source_dir = folder / f"src_{name}"
    source_dir.mkdir(parents=True, exist_ok=True)
    script = source_dir / f"{name.lower()}.py"
    script.write_text(_TEMPLATE.format(class_name=name, defect=defect))
    fmu = FmuBuilder.build_FMU(
        script, dest=folder, canGetAndSetFMUstate=True, canSerializeFMUstate=True
    )
    _complete_description(fmu, skip={"damping"} if defect == "missing_unit" else set())
    return Path(fmu)
