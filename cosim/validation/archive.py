"""The first check, run in the validator's process: the FMU is a ZIP archive whose
``modelDescription.xml`` can be read. When it fails, every other check is "not run"."""

from __future__ import annotations

from pathlib import Path

from fmpy.model_description import ModelDescription

from .checks import CheckContext, Outcome, register
from .harness import CheckFailure

ARCHIVE_CHECK = "fmu-archive"


def read_archive(fmu: Path, unzip_dir: Path) -> tuple[ModelDescription | None, str | None]:
    """Extract ``fmu`` into ``unzip_dir`` and read its model description.

    Returns
    -------
    model_description : ModelDescription or None
        The parsed model description (None when it cannot be read).
    problem : str or None
        What is wrong, in terms of the archive (never a temporary path); None when all is well.
    """
    import zipfile

    from fmpy import read_model_description

    try:
        with zipfile.ZipFile(fmu) as archive:
            names = set(archive.namelist())
            if "modelDescription.xml" not in names:
                return None, "the archive has no modelDescription.xml at its root"
            archive.extractall(unzip_dir)
    except (zipfile.BadZipFile, OSError, ValueError) as error:
        return None, f"not a readable ZIP archive: {error}"
    try:
        md = read_model_description(str(unzip_dir), validate=False)
    except Exception as error:  # fmpy raises many kinds on a broken description
        text = str(error).replace(str(unzip_dir), fmu.name) or type(error).__name__
        return None, f"modelDescription.xml cannot be read: {text}"
    return md, None


@register(
    ARCHIVE_CHECK,
    "model",
    "a ZIP archive with a readable modelDescription.xml",
    clause="FMI 2.0 §2.3 (FMU distribution: a ZIP file with modelDescription.xml at its root)",
    in_process=True,
)
def fmu_archive(ctx: CheckContext) -> Outcome:
    """Extract the archive and parse its model description (sets ``ctx.md``)."""
    md, problem = read_archive(ctx.fmu, ctx.unzip_dir)
    ctx.md = md
    if problem:
        raise CheckFailure(problem)
    return Outcome.ok(
        f"ZIP archive with a readable modelDescription.xml (model {md.modelName!r}, "
        f"FMI {md.fmiVersion})"
    )
