"""``DIR/sweep.json``, the manifest: the grid, each invocation of the sweep, and every attempt
of every job (run or shared preparation) with its outcome."""

from __future__ import annotations

import datetime as _dt
import json
import os
from pathlib import Path
from typing import Any

from cosil.runs.atomic import atomic_write_json
from cosil.runs.files import read_json
from cosil.sweep.jobs import Outcome
from cosil.sweep.rundirs import last_write, run_status

__all__ = ["MANIFEST", "Manifest", "now"]

MANIFEST = "sweep.json"


#: A job's name is joined to the sweep directory (``DIR/<name>``): one plain path component.
_NAME_RULE = (
    "a plain name: one path component (no '/', no NUL), not empty and not starting with '.' "
    "(so neither '.' nor '..')"
)
_OUTCOMES = ("completed", "interrupted", "failed")
_AFRESH = " (is this a cosil sweep manifest? move it away to start the sweep's record afresh)"


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_stamp(v: Any) -> bool:
    """A time stamp as :func:`now` writes it (ISO 8601), one that converts to seconds."""
    if not isinstance(v, str):
        return False
    try:
        _dt.datetime.fromisoformat(v).timestamp()
    except (ValueError, OverflowError, OSError):
        return False
    return True


def _is_text(v: Any) -> bool:
    return isinstance(v, str) and "\0" not in v


def _is_texts(v: Any) -> bool:
    return isinstance(v, list) and all(_is_text(x) for x in v)


#: Every field of an attempt the scheduler writes: (its test, what is allowed). ``start`` is
#: required: an attempt is recorded with it before its process starts.
_ATTEMPT = {
    "attempt": (lambda v: _is_int(v) and v >= 1, "a positive integer"),
    "action": (lambda v: v in ("train", "resume"), "'train' or 'resume'"),
    "start": (_is_stamp, "an ISO 8601 time stamp"),
    "log": (_is_text, "a path (a string without NUL)"),
    "end": (_is_stamp, "an ISO 8601 time stamp"),
    "outcome": (
        lambda v: v is None or v in _OUTCOMES,
        "null (still open) or one of 'completed', 'interrupted', 'failed'",
    ),
    "returncode": (lambda v: v is None or _is_int(v), "an integer or null"),
    "wall_time": (
        lambda v: v is None or _is_int(v) or isinstance(v, float),
        "a number of seconds or null",
    ),
    "host": (lambda v: isinstance(v, str), "a string"),
    "cpus": (
        lambda v: v is None or (isinstance(v, list) and all(_is_int(c) and c >= 0 for c in v)),
        "a list of core numbers or null",
    ),
    "detail": (lambda v: isinstance(v, str), "a string"),
}
_REQUIRED = ("start",)


def _bad(path: Path, where: str, value: Any, allowed: str) -> ValueError:
    shown = json.dumps(value)
    shown = shown if len(shown) <= 60 else shown[:57] + "..."
    return ValueError(f"{path}: {where} = {shown}; expected {allowed}{_AFRESH}")


def _check_job(path: Path, table: str, name: str, entry: Any) -> None:
    """One entry of ``runs`` or ``prepare``: its name, its attempts and (``prepare``) what
    its last successful attempt made."""
    if not name or name.startswith(".") or "/" in name or "\0" in name:
        shown = json.dumps(name)[:60]
        raise ValueError(f"{path}: {table} has a job named {shown}; expected {_NAME_RULE}{_AFRESH}")
    where = f"{table}.{name}"
    if not isinstance(entry, dict):
        raise _bad(path, where, entry, "a JSON object with a list of attempts")
    if not isinstance(entry.get("attempts"), list):
        raise _bad(path, f"{where}.attempts", entry.get("attempts"), "a JSON array of attempts")
    for i, attempt in enumerate(entry["attempts"]):
        here = f"{where}.attempts[{i}]"
        if not isinstance(attempt, dict):
            raise _bad(path, here, attempt, "a JSON object (one attempt)")
        for key in _REQUIRED:
            if key not in attempt:
                allowed = _ATTEMPT[key][1]
                raise ValueError(f"{path}: {here}.{key} is missing; expected {allowed}{_AFRESH}")
        for key, (test, allowed) in _ATTEMPT.items():
            if key in attempt and not test(attempt[key]):
                raise _bad(path, f"{here}.{key}", attempt[key], allowed)
    done = entry.get("done")
    if done is None:
        return
    if not isinstance(done, dict):
        raise _bad(path, f"{where}.done", done, "a JSON object with 'digests' and 'paths'")
    for key in ("digests", "paths"):
        if key in done and not _is_texts(done[key]):
            raise _bad(path, f"{where}.done.{key}", done[key], "a list of strings without NUL")


def _checked(data: Any, path: Path) -> dict[str, Any]:
    """``data`` if it has the manifest's shape (what this module and the scheduler write: every
    field the sweep reads back), else a ValueError naming the file, the field, its value and
    what is allowed."""
    shape = {"invocations": list, "runs": dict, "prepare": dict}
    if not isinstance(data, dict):
        raise ValueError(
            f"{path} holds a {type(data).__name__}; expected the sweep's manifest (a JSON "
            "object); move it away to start the sweep's record afresh"
        )
    for key, kind in shape.items():
        if not isinstance(data.get(key), kind):
            raise ValueError(
                f"{path}: {key!r} = {str(data.get(key))[:60]}; expected a JSON "
                f"{'array' if kind is list else 'object'} (is this a cosil sweep manifest?)"
            )
    try:
        json.dumps(data, allow_nan=False)  # as save() writes it
    except ValueError:
        raise ValueError(
            f"{path} holds NaN or Infinity, which is no JSON value and none cosil writes; move "
            "it away to start the sweep's record afresh"
        ) from None
    for table in ("runs", "prepare"):
        for name, entry in data[table].items():
            _check_job(path, table, name, entry)
    return data


def now() -> str:
    """The manifest's time stamps: UTC, ISO 8601, to the second."""
    return _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")


class Manifest:
    """``sweep.json``: every attempt of every job, rewritten atomically after each event."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.data: dict[str, Any] = {"version": 1, "invocations": [], "runs": {}, "prepare": {}}
        if os.path.lexists(path):
            self.data = _checked(read_json(path), path)

    def save(self) -> None:
        atomic_write_json(self.path, self.data)

    def entry(self, kind: str, name: str, **fields: Any) -> dict[str, Any]:
        table = self.data["runs" if kind == "run" else "prepare"]
        e = table.setdefault(name, {"attempts": []})
        e.update(fields)
        return e

    def attempts(self, kind: str, name: str) -> list[dict[str, Any]]:
        return self.entry(kind, name)["attempts"]

    def failures(self, name: str) -> int:
        return sum(a.get("outcome") == "failed" for a in self.attempts("run", name))

    def close_attempt(
        self, kind: str, name: str, outcome: Outcome, verdict: str, detail: str
    ) -> None:
        """Record how the last attempt of job ``name`` ended, and save."""
        attempt = self.attempts(kind, name)[-1]
        attempt.update(
            end=now(),
            outcome=verdict,
            returncode=outcome.returncode,
            wall_time=round(outcome.wall_time, 2),
            host=outcome.host,
            cpus=outcome.cpus,
        )
        if detail:
            attempt["detail"] = detail
        self.save()

    def close_orphans(self, out: Path) -> int:
        """Close the attempts a killed sweep process left open: ``completed`` if the run got
        there, else ``interrupted``; the wall time is estimated from the run's last write."""
        n = 0
        for kind, table in (("run", self.data["runs"]), ("prepare", self.data["prepare"])):
            for name, e in table.items():
                for a in e["attempts"]:
                    if a.get("outcome") is not None:
                        continue
                    path = out / name  # a plain name: checked when the manifest was read
                    done = kind == "run" and run_status(path) == "completed"
                    a["outcome"] = "completed" if done else "interrupted"
                    a["detail"] = "the sweep process died during this attempt"
                    if kind == "run":
                        last = last_write(path)
                    else:  # a preparation: its log's last write; with no log recorded, none
                        last = last_write(Path(a["log"])) if a.get("log") else None
                    start = _dt.datetime.fromisoformat(a["start"]).timestamp()
                    if last is not None and last >= start:
                        a["wall_time"] = round(last - start, 2)
                    n += 1
        return n
