"""Worker process: run ONE check on one extracted FMU and write its outcome as JSON.

Usage (by :mod:`cosim.validation.runner` only)::

    python -m cosim.validation.worker JOB.json

``JOB.json`` holds ``check``, ``fmu``, ``unzip_dir``, ``options``, ``progress`` (the file the FMI
call in progress is written to) and ``result`` (where the outcome goes). The worker leaves with
``os._exit`` right after writing the result, so nothing of the FMU runs at interpreter shutdown,
except for a check registered with ``clean_exit``: its worker exits normally (``atexit``
handlers, finalisers, the libraries' static destructors), and the runner judges its exit status.
"""

from __future__ import annotations

import json
import os
import sys
import traceback
from dataclasses import asdict
from pathlib import Path

from .checks import Outcome

try:
    import resource
except ImportError:  # pragma: no cover - not on Windows
    resource = None  # type: ignore[assignment]


def _outcome_dict(job: dict) -> dict:
    from fmpy import read_model_description
    from fmpy.fmi1 import FMICallException

    from .checks import CheckContext, Options, load_all
    from .harness import CallTracker, CheckFailure, NotRun, describe_call_error
    from .logger_check import logger_use

    tracker = CallTracker(Path(job["progress"]))
    check = load_all()[job["check"]]
    tracker.mark("reading modelDescription.xml")
    try:
        md = read_model_description(job["unzip_dir"], validate=False)
    except Exception as error:  # the model description itself is broken
        return {"verdict": "fail", "detail": f"cannot read modelDescription.xml: {error}"}
    ctx = CheckContext(
        Path(job["fmu"]), Path(job["unzip_dir"]), md, tracker, Options(**job["options"])
    )
    try:
        outcome = check.function(ctx)
    except NotRun as error:
        outcome = Outcome.not_run(str(error))
    except CheckFailure as error:
        outcome = Outcome.failed(error)
    except FMICallException as error:
        outcome = Outcome("fail", describe_call_error(error, ctx.log))
    except Exception as error:
        outcome = Outcome(
            "error",
            f"{type(error).__name__}: {error}",
            {"traceback": traceback.format_exc(limit=8)},
        )
    result = asdict(_concluded(outcome, ctx.partial_steps) if check.needs_steps else outcome)
    use = logger_use(ctx.log, md)
    if use:
        result["data"]["logger"] = use
    return result


def _concluded(outcome: Outcome, partial_steps: list[str]) -> Outcome:
    """A check that passed (or found itself not applicable) although one of its runs ended on
    a step the FMU completed only in part could not take its steps: it is inconclusive."""
    if outcome.verdict not in ("pass", "skip") or not partial_steps:
        return outcome
    reason = partial_steps[0]
    detail = outcome.detail if reason in outcome.detail else f"{outcome.detail}; {reason}"
    return Outcome.inconclusive(f"inconclusive: {detail}", **outcome.data)


def main(argv: list[str] | None = None) -> int:
    """Run the job described by ``argv[0]``; exits through ``os._exit`` unless a clean exit is
    what the check is about."""
    argv = sys.argv[1:] if argv is None else argv
    job = json.loads(Path(argv[0]).read_text())
    if resource is not None:  # a crashing FMU must not leave core dumps behind
        resource.setrlimit(resource.RLIMIT_CORE, (0, 0))
    result = _outcome_dict(job)
    target = Path(job["result"])
    partial = target.with_suffix(".partial")
    partial.write_text(json.dumps(result, default=str))
    partial.replace(target)
    sys.stdout.flush()
    sys.stderr.flush()
    if job.get("clean_exit"):
        sys.exit(0)
    os._exit(0)


if __name__ == "__main__":
    main()
