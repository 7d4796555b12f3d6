"""Reports of a validation run: a terminal table, JUnit XML for CI systems, and JSON."""

from __future__ import annotations

import json
import math
import re
import shutil
import textwrap
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

from .runner import FmuReport

__all__ = ["format_table", "write_json", "write_junit"]

_MARK = {
    "pass": "PASS",
    "fail": "FAIL",
    "warn": "WARN",
    "inconclusive": "INCONCLUSIVE",
    "skip": "skip",
    "not-run": "not run",
    "error": "ERROR",
}


_JUNIT_TAG = {
    "fail": "failure",
    "error": "error",
    "inconclusive": "skipped",
    "skip": "skipped",
    "not-run": "skipped",
}
_NOT_XML = re.compile("[^\t\n\r\x20-\ud7ff\ue000-\ufffd\U00010000-\U0010ffff]")


def _xml_text(text: str) -> str:
    """``text`` without the characters XML 1.0 cannot hold (an FMU's log may contain any)."""
    return _NOT_XML.sub("\ufffd", text)


def _clip(text: str, width: int) -> str:
    text = " ".join(text.split())
    return text if len(text) <= width else text[: max(0, width - 1)] + "…"


def format_table(reports: Sequence[FmuReport], width: int | None = None) -> str:
    """A plain-text table per FMU (check, verdict, detail), regression deviations, a summary.

    Details too long for the table are printed in full below it for failed checks.

    Parameters
    ----------
    reports : sequence of FmuReport
        One report per validated FMU.
    width : int or None
        Line width; default the terminal's (at least 80).
    """
    width = width or max(80, shutil.get_terminal_size((100, 24)).columns)
    lines: list[str] = []
    for report in reports:
        results = report.results
        name_w = max([len("check"), *(len(r.name) for r in results)])
        mark_w = max([len("verdict"), *(len(_MARK[r.verdict]) for r in results)])
        detail_w = max(20, width - name_w - mark_w - 6)
        lines.append(f"{report.model}  ({report.fmu})")
        lines.append(f"  {'check':<{name_w}}  {'verdict':<{mark_w}}  detail")
        lines.append(f"  {'-' * name_w}  {'-' * mark_w}  {'-' * min(detail_w, 40)}")
        for r in results:
            lines.append(
                f"  {r.name:<{name_w}}  {_MARK[r.verdict]:<{mark_w}}  {_clip(r.detail, detail_w)}"
            )
        for r in results:
            signals = r.data.get("signals") if r.name == "regression" else None
            if signals:
                lines.append("")
                lines.append(_deviation_table(signals))
        clipped = [
            r
            for r in results
            if r.verdict in ("fail", "warn", "inconclusive", "error")
            and _clip(r.detail, detail_w) != r.detail
        ]
        for r in clipped:  # the whole text of every failure the table had to cut
            lines.append("")
            lines += textwrap.wrap(
                f"{r.name}: {r.detail}", width - 2, initial_indent="  ", subsequent_indent="    "
            )
        if clipped:
            lines.append("")
        counts = {v: sum(r.verdict == v for r in results) for v in _MARK}
        verdict = "PASSED" if report.passed else "FAILED"
        lines.append(
            f"  {verdict}: {counts['pass']} passed, {counts['fail']} failed, "
            f"{counts['warn']} warnings, {counts['inconclusive']} inconclusive, "
            f"{counts['not-run']} not run, {counts['error']} errors, "
            f"{counts['skip']} not applicable"
        )
        lines.append("")
    return "\n".join(lines)


def _deviation_table(signals: list[dict]) -> str:
    name_w = max(len("signal"), *(len(s["signal"]) for s in signals))
    rows = [
        f"  {'signal':<{name_w}}  {'max |dev|':>10}  {'at t':>9}  {'rtol':>8}  {'atol':>8}  "
        f"{'of band':>8}  verdict"
    ]
    for s in signals:
        rows.append(
            f"  {s['signal']:<{name_w}}  {s['max_abs_deviation']:>10.3g}  {s['time']:>9.4g}  "
            f"{s['rtol']:>8.2g}  {s['atol']:>8.2g}  {s['worst_ratio']:>8.2g}  "
            f"{'ok' if s['passed'] else 'FAIL'}"
        )
    return "\n".join(rows)


def _json_safe(value: object) -> object:
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def write_json(reports: Sequence[FmuReport], path: Path) -> None:
    """Write the JSON report: ``{"passed": bool, "fmus": [{fmu, model, passed, checks}]}``."""
    document = {
        "tool": "neurofmu validate",
        "passed": all(report.passed for report in reports),
        "fmus": [report.to_dict() for report in reports],
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_json_safe(document), indent=2, allow_nan=False) + "\n")


def write_junit(reports: Sequence[FmuReport], path: Path) -> None:
    """Write JUnit XML: one ``<testsuite>`` per FMU, one ``<testcase>`` per check.

    A failed check becomes ``<failure>``, a check that could not run ``<error>``, a check not
    applicable to the FMU ``<skipped>``, a check prevented by another check's failure
    ``<skipped>`` with its "not run: ..." message, an inconclusive check ``<skipped>`` with its
    "inconclusive: ..." message; a warning passes, its detail in
    ``<system-out>``. The detail is both the message and the text.
    """
    suites = ET.Element("testsuites", name="neurofmu validate")
    totals = {"tests": 0, "failures": 0, "errors": 0, "skipped": 0, "time": 0.0}
    for report in reports:
        results = report.results
        counts = {
            "tests": len(results),
            "failures": sum(r.verdict == "fail" for r in results),
            "errors": sum(r.verdict == "error" for r in results),
            "skipped": sum(r.verdict in ("skip", "not-run", "inconclusive") for r in results),
            "time": sum(r.duration for r in results),
        }
        for key, value in counts.items():
            totals[key] += value
        suite = ET.SubElement(
            suites,
            "testsuite",
            {"name": report.model, **{k: _attr(v) for k, v in counts.items()}},
        )
        ET.SubElement(ET.SubElement(suite, "properties"), "property", name="fmu", value=report.fmu)
        for r in results:
            case = ET.SubElement(
                suite,
                "testcase",
                classname=f"{report.model}.{r.group}",
                name=r.name,
                time=_attr(r.duration),
            )
            tag = _JUNIT_TAG.get(r.verdict)
            if r.verdict == "warn":
                ET.SubElement(case, "system-out").text = _xml_text(f"WARNING: {r.detail}")
            if tag:
                element = ET.SubElement(case, tag, message=_xml_text(_clip(r.detail, 500)))
                extra = r.data.get("stderr") or r.data.get("traceback") or ""
                element.text = _xml_text(r.detail + (f"\n\n{extra}" if extra else ""))
    for key, value in totals.items():
        suites.set(key, _attr(value))
    path.parent.mkdir(parents=True, exist_ok=True)
    ET.ElementTree(suites).write(path, encoding="utf-8", xml_declaration=True)


def _attr(value: float) -> str:
    return f"{value:.3f}" if isinstance(value, float) else str(value)
