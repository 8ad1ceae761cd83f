"""The one place figures are made and written: matplotlib on its file-only Agg backend."""

from __future__ import annotations

import errno
import os
import shutil
from pathlib import Path
from typing import Any


def pyplot() -> Any:
    """``matplotlib.pyplot`` on the Agg backend (no display needed); imported on first use."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig: Any, path: str | Path, *, dpi: int) -> Path:
    """Lay out ``fig``, write it to ``path`` (its folder made if needed) and close it.

    The figure goes to a temporary file beside ``path``, renamed over it when whole, so that a
    full disk leaves no half-written figure that a resumed run would take as made; a full disk
    is an ``OSError`` (ENOSPC) naming ``path`` (matplotlib's PNG writer reports it as an
    unrelated ``AttributeError``)."""
    from assemblylearn.storage import temp_beside

    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = temp_beside(out)
    os.close(fd)
    try:
        fig.savefig(tmp, dpi=dpi, format=out.suffix.lstrip(".") or "png")
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, out)
    except Exception as exc:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(exc, OSError) and exc.errno != errno.ENOSPC:
            raise
        if disk_full(out.parent):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(out)) from exc
        raise
    finally:
        pyplot().close(fig)
    return out


def disk_full(folder: Path, margin_bytes: int = 1 << 20) -> bool:
    """Whether the file system holding ``folder`` has less than ``margin_bytes`` free."""
    try:
        return shutil.disk_usage(folder).free < margin_bytes
    except OSError:
        return False
