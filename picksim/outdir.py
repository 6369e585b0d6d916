"""Output folders that runs resume in: claimed with a settings marker, files written whole."""

from __future__ import annotations

import json
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from picksim.errors import UsageError


def write_atomic(path: Path, data: bytes | Callable[[Path], None]) -> None:
    """Write a file so that readers see the old one or the whole new one, never a part:
    `data`, or what `data(tmp)` writes to a temporary path beside it (a figure's savefig)."""
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}{path.suffix}")
    try:
        if isinstance(data, bytes):
            tmp.write_bytes(data)
        else:
            data(tmp)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def claim_folder(out: Path, marker: str, request: dict[str, Any], what: str,
                 subfolders: tuple[str, ...] = (),
                 comparable: Callable[[dict[str, Any]], Any] = lambda r: r) -> None:
    """Create `out` (and its subfolders), or check that the settings stored in its marker
    file match `request` (as seen through `comparable`), so that a rerun resumes its own
    work and never mixes in work made with other settings. The marker is (re)written."""
    try:
        out.mkdir(parents=True, exist_ok=True)
        for sub in subfolders:
            (out / sub).mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"cannot create {what} {out}: {exc.strerror}") from None
    if not os.access(out, os.W_OK):
        raise UsageError(f"{what} {out} is not writable")
    path = out / marker
    previous = _stored(path)
    if previous is not None and comparable(previous) != comparable(request):
        raise UsageError(f"{out} holds work made with other settings; use another --out")
    write_atomic(path, json.dumps(request, indent=2).encode())


def holds(out: Path, marker: str, request: dict[str, Any],
          comparable: Callable[[dict[str, Any]], Any] = lambda r: r) -> bool:
    """Whether `out` already holds work of these settings, as `claim_folder` would accept
    it, read without writing anything (False where claim_folder would refuse)."""
    if not os.access(out, os.W_OK):
        return False
    try:
        previous = _stored(out / marker)
    except UsageError:
        return False
    return previous is not None and comparable(previous) == comparable(request)


def _stored(path: Path) -> Any:
    """The settings a marker file holds, None where there is none; corrupt: a usage error."""
    if not path.exists():
        return None
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError:
        raise UsageError(f"{path} is corrupt; use another --out") from None
