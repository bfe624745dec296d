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


def _checked(data: Any, path: Path) -> dict[str, Any]:
    """``data`` if it has the manifest's shape (what this module writes), else a ValueError
    naming the file and what is off."""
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
            if (
                not isinstance(entry, dict)
                or not isinstance(entry.get("attempts"), list)
                or any(not isinstance(a, dict) for a in entry["attempts"])
            ):
                raise ValueError(f"{path}: {table}[{name!r}] has no list of attempt objects")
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
                    path = out / name
                    done = kind == "run" and run_status(path) == "completed"
                    a["outcome"] = "completed" if done else "interrupted"
                    a["detail"] = "the sweep process died during this attempt"
                    last = last_write(path if kind == "run" else Path(a.get("log", "")))
                    start = _dt.datetime.fromisoformat(a["start"]).timestamp()
                    if last is not None and last >= start:
                        a["wall_time"] = round(last - start, 2)
                    n += 1
        return n
