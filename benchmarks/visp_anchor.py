"""ViSP anchor timing for the per-arm servo step.

The C++ benchmark ``benchmarks/visp_pbvs.cpp`` (a copy of the workplace's shared anchor) times ViSP's
PBVS control law in joint space (``vpServo::EYEINHAND_L_cVe_eJe``: pose error -> 7 joint velocities), the
same problem the project's per-arm servo step solves.  This module compiles it once into a cache directory
keyed by the source hash, runs it and parses the ``visp_pbvs_arm_step_us X`` line it prints.

Every public function returns ``(value, note)``: ``value`` is microseconds per step and ``note`` is
``"ViSP <version>"``, or ``value`` is ``None`` and ``note`` says why (missing source, ViSP, compiler, failed
build or run).  Nothing here raises.

Environment:
    DUALSERVO_VISP_BENCH: path to the ``.cpp`` to use instead of the default.
    CXX: C++ compiler to use (default: first of ``g++``, ``c++``, ``clang++`` on ``PATH``).
    XDG_CACHE_HOME: cache root (default ``~/.cache``); binaries go to ``dualservo/visp_pbvs/<hash>/``.
"""

from __future__ import annotations

import hashlib
import os
import re
import shlex
import shutil
import statistics
import subprocess
import tempfile
from pathlib import Path

__all__ = ["visp_median_us", "visp_step_us"]

ENV_SOURCE = "DUALSERVO_VISP_BENCH"
DEFAULT_SOURCE = Path(__file__).resolve().parent / "visp_pbvs.cpp"  # a copy of the shared anchor
INSTALL_HINT = "install it with: sudo apt-get update -qq; sudo apt-get install -y libvisp-dev"
VISP_HEADER = Path("/usr/include/visp3/core/vpConfig.h")
# Used only when pkg-config is unavailable but the ViSP headers are present.
FALLBACK_FLAGS = ["-fopenmp", "-std=c++17", "-lvisp_vs", "-lvisp_visual_features", "-lvisp_core"]
COMPILE_TIMEOUT_S = 300.0
RUN_TIMEOUT_S = 600.0

_RESULT_RE = re.compile(r"visp_pbvs_arm_step_us\s+([0-9]+(?:\.[0-9]*)?(?:[eE][-+]?[0-9]+)?)")


def _run(cmd: list[str], timeout: float) -> subprocess.CompletedProcess[str]:
    """Run ``cmd`` without a shell, capturing text output."""
    return subprocess.run(cmd, capture_output=True, text=True, timeout=timeout, check=False)


def _tail(text: str, n_lines: int = 5) -> str:
    """Last ``n_lines`` non-empty lines of ``text``, joined with `` | ``."""
    lines = [line for line in text.strip().splitlines() if line.strip()]
    return " | ".join(lines[-n_lines:])


def _source_path() -> Path:
    """The benchmark source: ``$DUALSERVO_VISP_BENCH`` if set, else the repository-relative default."""
    override = os.environ.get(ENV_SOURCE)
    return Path(override).expanduser() if override else DEFAULT_SOURCE


def _header_version() -> str | None:
    """ViSP version parsed from ``vpConfig.h``, or ``None`` if the header is absent or unparsable."""
    try:
        text = VISP_HEADER.read_text(errors="replace")
    except OSError:
        return None
    parts = [re.search(rf"#\s*define\s+VISP_VERSION_{key}\s+(\d+)", text) for key in ("MAJOR", "MINOR", "PATCH")]
    return ".".join(m.group(1) for m in parts if m) or "unknown version"


def _visp_build_info() -> tuple[str, list[str]] | str:
    """``(version, compiler flags)`` for the installed ViSP, or a reason string when it is not found."""
    if shutil.which("pkg-config") and _run(["pkg-config", "--exists", "visp"], 30.0).returncode == 0:
        version = _run(["pkg-config", "--modversion", "visp"], 30.0).stdout.strip() or "unknown version"
        flags = _run(["pkg-config", "--cflags", "--libs", "visp"], 30.0)
        if flags.returncode == 0:
            return version, shlex.split(flags.stdout)
    header_version = _header_version()
    if header_version is not None:
        return header_version, list(FALLBACK_FLAGS)
    return f"ViSP not found (pkg-config visp fails and {VISP_HEADER} is absent); {INSTALL_HINT}"


def _compiler() -> str | None:
    """Path of the C++ compiler to use, or ``None``."""
    candidates = [os.environ["CXX"]] if os.environ.get("CXX") else ["g++", "c++", "clang++"]
    for name in candidates:
        found = shutil.which(name)
        if found:
            return found
    return None


def _cache_dir() -> Path:
    """Root of the binary cache."""
    root = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(root) / "dualservo" / "visp_pbvs"


def _build(source: Path, compiler: str, flags: list[str]) -> Path | str:
    """Compile ``source`` once (cached by source, compiler and flags); the binary path, or a reason string."""
    digest = hashlib.sha256()
    digest.update(source.read_bytes())
    digest.update("\0".join([compiler, *flags]).encode())
    out_dir = _cache_dir() / digest.hexdigest()[:16]
    binary = out_dir / "visp_pbvs"
    if binary.is_file() and os.access(binary, os.X_OK):
        return binary
    out_dir.mkdir(parents=True, exist_ok=True)
    # Build to a private name then rename, so concurrent callers never run a half-written binary.
    fd, tmp_name = tempfile.mkstemp(prefix="visp_pbvs.", suffix=".tmp", dir=out_dir)
    os.close(fd)
    cmd = [compiler, "-O2", "-o", tmp_name, str(source), *flags]
    try:
        proc = _run(cmd, COMPILE_TIMEOUT_S)
        if proc.returncode != 0:
            return f"compiling {source} failed (rc {proc.returncode}): {_tail(proc.stderr)}; command: {shlex.join(cmd)}"
        os.replace(tmp_name, binary)
    finally:
        Path(tmp_name).unlink(missing_ok=True)
    return binary


def _step_us(repeats: int) -> tuple[float | None, str]:
    """Body of :func:`visp_step_us`; may raise ``OSError`` or ``subprocess.SubprocessError``."""
    source = _source_path()
    if not source.is_file():
        return None, f"ViSP benchmark source not found at {source} (set {ENV_SOURCE} to the visp_pbvs.cpp path)"
    info = _visp_build_info()
    if isinstance(info, str):
        return None, info
    version, flags = info
    compiler = _compiler()
    if compiler is None:
        return None, "no C++ compiler found (set CXX or: sudo apt-get install -y g++)"
    binary = _build(source, compiler, flags)
    if isinstance(binary, str):
        return None, binary
    proc = _run([str(binary), str(int(repeats))], RUN_TIMEOUT_S)
    if proc.returncode != 0:
        return None, f"{binary} failed (rc {proc.returncode}): {_tail(proc.stderr or proc.stdout)}"
    match = _RESULT_RE.search(proc.stdout)
    if match is None:
        return None, f"no 'visp_pbvs_arm_step_us' line in the output of {binary}: {_tail(proc.stdout)!r}"
    return float(match.group(1)), f"ViSP {version}"


def visp_step_us(repeats: int = 200000) -> tuple[float | None, str]:
    """Time one ViSP PBVS joint-space step.

    Args:
        repeats: Control-law evaluations timed in one run of the benchmark binary.

    Returns:
        ``(microseconds per step, "ViSP <version>")``, or ``(None, reason)`` if the source, ViSP or a compiler is
        missing, or building or running the benchmark fails.  Never raises.
    """
    if repeats < 1:
        return None, f"repeats must be >= 1, got {repeats}"
    try:
        return _step_us(repeats)
    except subprocess.TimeoutExpired as exc:
        return None, f"timed out after {exc.timeout:.0f} s: {shlex.join(str(a) for a in exc.cmd)}"
    except Exception as exc:  # the contract is "never raises": report anything unexpected as a reason
        return None, f"ViSP benchmark error: {type(exc).__name__}: {exc}"


def visp_median_us(runs: int = 5, repeats: int = 200000) -> tuple[float | None, str]:
    """Median of :func:`visp_step_us` over ``runs`` runs.

    Returns:
        ``(median microseconds per step, "ViSP <version>")``, or ``(None, reason)`` as soon as one run fails.
        Never raises.
    """
    if runs < 1:
        return None, f"runs must be >= 1, got {runs}"
    values: list[float] = []
    note = ""
    for _ in range(runs):
        value, note = visp_step_us(repeats)
        if value is None:
            return None, note
        values.append(value)
    return statistics.median(values), note


if __name__ == "__main__":
    step_us, step_note = visp_median_us()
    if step_us is None:
        print(f"visp_pbvs_arm_step_us unavailable: {step_note}")
    else:
        print(f"visp_pbvs_arm_step_us {step_us:.3f} (median of 5, {step_note})")
