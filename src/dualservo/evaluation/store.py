"""Where an evaluation keeps its trials: one JSON file per trial and mode, written atomically.

The folder's ``evaluation.json`` names what the evaluation is (scenario, gap,
calibration, time limit, the settings file's digest). A trial's file appears
whole or not at all (written beside, then renamed), so an evaluation killed at
any moment and resumed runs every trial exactly once. A folder that holds
another evaluation, or other files, is refused before anything is written.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from dualservo.errors import DualservoError
from dualservo.evaluation.spec import TrialSpec

MANIFEST = "evaluation.json"
TRIALS = "trials"
INVOCATIONS = "invocations.jsonl"  # one line per invocation that ran trials: how many, how fast


def identity(scenario: str, gap: str, calibrate: bool, time_limit_s: float | None,
             settings_file: str | None, teach: bool = False, robot: str | None = None,
             calibrate_arms: bool = False) -> dict[str, Any]:
    """What makes two sets of trials one evaluation (modes and seeds may grow on resume). ``teach``, ``robot``
    and ``calibrate_arms`` are named only when set, so that evaluations stored before they existed still resume."""
    digest = None
    if settings_file is not None:
        digest = hashlib.sha256(Path(settings_file).read_bytes()).hexdigest()[:16]
    return {"scenario": scenario, "gap": gap, "calibrate": calibrate, "time_limit_s": time_limit_s,
            "settings_file": settings_file, "settings_sha256": digest, **({"teach": True} if teach else {}),
            **({"robot": robot} if robot is not None else {}), **({"calibrate_arms": True} if calibrate_arms else {})}


def write_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see the old file or the whole new one, never a part."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, 0o644)  # mkstemp makes it private; results are for everyone to read
        with os.fdopen(fd, "w") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class ResultStore:
    def __init__(self, folder: Path, evaluation: dict[str, Any], resume: bool) -> None:
        self.folder = folder
        self.trials = folder / TRIALS
        manifest = folder / MANIFEST
        if manifest.exists():
            try:
                stored = json.loads(manifest.read_text())["evaluation"]
            except (ValueError, KeyError) as e:
                raise DualservoError(f"{manifest}: not an evaluation manifest ({e}); choose another --out") from None
            if stored != evaluation:
                differ = ", ".join(f"{k} {stored.get(k)!r} there, {evaluation.get(k)!r} now"
                                   for k in dict.fromkeys([*evaluation, *stored]) if stored.get(k) != evaluation.get(k))
                raise DualservoError(f"{folder} holds another evaluation ({differ}); choose another --out")
            if not resume and any(self.trials.glob("*.json")):
                raise DualservoError(f"{folder} already holds trials of this evaluation; pass --resume to go on "
                                     "with it, or choose another --out")
        elif folder.exists() and any(folder.iterdir()):
            raise DualservoError(f"{folder} is not empty and holds no evaluation; choose another --out")
        else:
            write_atomic(manifest, json.dumps({"evaluation": evaluation}, indent=2) + "\n")
        self.trials.mkdir(parents=True, exist_ok=True)

    def path(self, spec: TrialSpec) -> Path:
        return self.trials / f"{spec.key}.json"

    def done(self, spec: TrialSpec) -> bool:
        return self.path(spec).exists()

    def write(self, result: dict[str, Any]) -> Path:
        path = self.path(TrialSpec.from_dict(result["spec"]))
        write_atomic(path, json.dumps(result, indent=2) + "\n")
        return path

    def load(self, spec: TrialSpec) -> dict[str, Any]:
        return dict(json.loads(self.path(spec).read_text()))

    def log_invocation(self, entry: dict[str, Any]) -> None:
        with (self.folder / INVOCATIONS).open("a") as f:
            f.write(json.dumps(entry) + "\n")

    def invocations(self) -> list[dict[str, Any]]:
        path = self.folder / INVOCATIONS
        if not path.exists():
            return []
        return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
