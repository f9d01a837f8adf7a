"""Output folders checked before any computing: a folder the command will write into must be
creatable and writable, so that a long run never ends in a traceback at its last step.
"""

import os
import tempfile

__all__ = ["DestinationError", "ensure_writable_folder"]


class DestinationError(ValueError):
    """An output folder that cannot be written; the message says why."""


def ensure_writable_folder(path: str | os.PathLike[str]) -> None:
    """Create ``path`` (and its parents) if missing and prove it writable with a probe file.

    Raises
    ------
    DestinationError
        If ``path`` is an existing file, lies under a file, or cannot be created or written
        (read-only folder or file system, no permission), with the reason.
    """
    path = os.fspath(path)
    if os.path.exists(path) and not os.path.isdir(path):
        raise DestinationError(f"{path} exists and is not a folder")
    parent = path
    while parent and not os.path.exists(parent):
        parent = os.path.dirname(parent.rstrip(os.sep)) or ("." if not os.path.isabs(path) else "")
    if parent and not os.path.isdir(parent):
        raise DestinationError(f"cannot create {path}: {parent} is a file")
    try:
        os.makedirs(path, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=path, prefix=".pvs-verify-probe-"):
            pass
    except OSError as exc:
        raise DestinationError(f"cannot write into {path}: {exc.strerror or exc}") from None
