"""Build every neurofmu FMU into ``dist/`` and validate each one with fmpy.

Usage::

    python build_fmu.py                      # NeuroController.fmu, NeuroControllerNative.fmu
                                             # (n = 2), TwoLinkRobot.fmu, ReferenceTrajectory.fmu
    python build_fmu.py --n 3 --only controller --dist out/
    python build_fmu.py --only native        # NeuroControllerNative.fmu alone (no Python in it)
    python build_fmu.py --n-constraints 4   # controller with QP constraint rows a0[k,j], b0[k] (77)
    python build_fmu.py --plant plant_models/robots/ur5.urdf   # dist/ur5.fmu, ur5_baseline.fmu,
                                                              # ur5_reference.fmu (n = 6)

The build is idempotent: re-running overwrites the FMUs with identical content. Any problem
reported by ``fmpy.validation.validate_fmu`` fails the build with a non-zero exit code.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

TARGETS = ("controller", "native", "plant", "reference")
PRESETS = ("paper", "velocity")  # fmu_controller.variables.PRESETS (not imported: no numpy here)
COMPENSATORS = ("pd", "exact", "approximate", "sliding", "local_optimal", "none")


class BuildError(RuntimeError):
    """An FMU could not be built or failed validation."""


def validate(fmu: Path) -> None:
    """Run fmpy's validation on ``fmu`` and raise :class:`BuildError` on any problem."""
    from fmpy.validation import validate_fmu

    problems = validate_fmu(str(fmu))
    if problems:
        raise BuildError(f"{fmu.name} failed fmpy validation: " + "; ".join(problems))


def build(
    dist: Path,
    n: int = 2,
    only: Sequence[str] = TARGETS,
    n_constraints: int | None = None,
    preset: str = "paper",
    compensator: str | None = None,
    plants: Sequence[Path] = (),
) -> list[Path]:
    """Build the requested FMUs into ``dist`` and validate them.

    Parameters
    ----------
    dist : Path
        Output folder, created if missing.
    n : int
        Dimension of the neural state of the controller FMUs (structural).
    only : sequence of {"controller", "native", "plant", "reference"}
        Which FMUs to build: the pythonfmu controller, the native (C) controller, the plant,
        the reference-trajectory FMU (the reference and excitation signals, n joints).
    n_constraints : int, optional
        Rows of the controller's QP constraint ``A0 (U1 + U) <= B0`` of (77) (structural);
        default: none, the paper's unconstrained configuration.
    preset : {"paper", "velocity"}
        Parameter defaults of both controller FMUs: the paper's printed (position-level)
        configuration, or ``ControllerConfig.velocity_level(compensator, n=n)`` for a robot
        (any n; every default per joint).
    compensator : str, optional
        The velocity preset's compensator (default: local optimal).
    plants : sequence of Path
        URDF files: a serial-arm plant FMU ``<robot>.fmu`` each (n fixed by the URDF),
        ``<robot>_baseline.fmu``, its model-based reference controllers (nominal model), and
        ``<robot>_reference.fmu``, the reference-trajectory FMU for its n joints.

    Returns
    -------
    list of Path
        The built and validated FMUs.
    """
    if "controller" in only or "native" in only:  # a bad preset fails before anything is built
        from fmu_controller.variables import variable_table

        variable_table(n, n_constraints, preset, compensator)
    dist.mkdir(parents=True, exist_ok=True)
    built = []
    if "plant" in only:
        from plant_models.build import build_plant_fmu

        built.append(build_plant_fmu(dist))
    if "reference" in only:
        from plant_models.build import build_reference_fmu

        built.append(build_reference_fmu(dist, n=n))
    if plants:
        from plant_models.build import build_arm_fmu, build_arm_reference_fmu, build_baseline_fmu
        from plant_models.urdf import UrdfError

        for urdf in plants:
            try:
                built += [build_arm_fmu(urdf, dist), build_baseline_fmu(urdf, dist)]
            except UrdfError as error:
                raise ValueError(f"--plant {urdf}: {error}") from error
            built.append(build_arm_reference_fmu(urdf, dist))
    if "controller" in only:
        from fmu_controller.build import build_controller_fmu

        built.append(
            build_controller_fmu(
                dist, n=n, n_constraints=n_constraints, preset=preset, compensator=compensator
            )
        )
    if "native" in only:
        from fmu_controller.native_fmu.build import NativeBuildError, build_native_controller_fmu

        try:
            built.append(
                build_native_controller_fmu(
                    dist, n=n, n_constraints=n_constraints, preset=preset, compensator=compensator
                )
            )
        except NativeBuildError as error:
            raise BuildError(str(error)) from error
    for fmu in built:
        validate(fmu)
    return built


def main(argv: Sequence[str] | None = None) -> int:
    """Command-line entry point; returns the process exit code."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dist", type=Path, default=Path("dist"), help="output folder")
    parser.add_argument("--n", type=int, default=2, help="controller state dimension")
    parser.add_argument(
        "--n-constraints", type=int, default=None, help="rows of the QP constraint A0 (U1+U) <= B0"
    )
    parser.add_argument(
        "--only", choices=TARGETS, action="append", help="build only this FMU (repeatable)"
    )
    parser.add_argument(
        "--plant",
        type=Path,
        action="append",
        default=[],
        metavar="URDF",
        help="build a serial-arm plant FMU <robot>.fmu, its model-based baselines "
        "<robot>_baseline.fmu and its reference trajectory <robot>_reference.fmu from this URDF "
        "(repeatable); alone, only these are built (add --only to build others too)",
    )
    parser.add_argument(
        "--preset",
        choices=PRESETS,
        default="paper",
        help="parameter defaults of the controller FMUs: the paper's printed position-level "
        "configuration (default), or velocity level, the one to use on a robot",
    )
    parser.add_argument(
        "--compensator",
        choices=COMPENSATORS,
        default=None,
        help="compensator of the velocity preset (default: local_optimal)",
    )
    args = parser.parse_args(argv)
    if args.n < 1:
        print(f"build_fmu: --n: must be a positive integer, got {args.n}", file=sys.stderr)
        return 2
    if args.n_constraints is not None and args.n_constraints < 0:
        print(
            f"build_fmu: --n-constraints: must be >= 0, got {args.n_constraints}", file=sys.stderr
        )
        return 2
    if args.compensator is not None and args.preset != "velocity":
        print("build_fmu: --compensator: only with --preset velocity", file=sys.stderr)
        return 2
    try:
        targets = args.only or (() if args.plant else TARGETS)
        for fmu in build(
            args.dist,
            n=args.n,
            only=targets,
            n_constraints=args.n_constraints,
            preset=args.preset,
            compensator=args.compensator,
            plants=args.plant,
        ):
            print(f"built and validated {fmu}")
    except BuildError as error:
        print(f"build_fmu: {error}", file=sys.stderr)
        return 1
    except ValueError as error:  # e.g. an invalid preset configuration
        print(f"build_fmu: {error}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
