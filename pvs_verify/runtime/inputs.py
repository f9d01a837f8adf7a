"""Input files (a scenario, a repair specification) read safely: a regular file of at most
:data:`MAX_INPUT_BYTES`, read with one bounded read and parsed as TOML. A device, a pipe or a
folder is refused at once (``/dev/zero`` would never end), and so is a larger file; every
problem is an :class:`InputError` of one line.
"""

import os
import stat
import sys
import tomllib
from typing import Any

__all__ = ["MAX_INPUT_BYTES", "InputError", "read_toml"]

#: Largest input file: a scenario or specification is a few hundred bytes.
MAX_INPUT_BYTES = 1_000_000


class InputError(ValueError):
    """An input file that cannot be read or parsed; the message says why."""


def read_toml(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The TOML document in ``path``.

    Returns
    -------
    dict

    Raises
    ------
    InputError
        A missing or unreadable file, one that is not a regular file or is larger than
        :data:`MAX_INPUT_BYTES`, or not valid TOML (integers of more digits than Python converts
        and nesting deeper than its recursion limit included).
    """
    try:
        # Non-blocking: opening a pipe with no writer returns at once (and is refused below).
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except FileNotFoundError:
        raise InputError(f"no such file: {path}") from None
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    try:
        info = os.fstat(fd)
        if not stat.S_ISREG(info.st_mode):
            what = "a folder" if stat.S_ISDIR(info.st_mode) else "a device, pipe or socket"
            raise InputError(f"not a regular file ({what})")
        with open(fd, "rb", closefd=False) as fh:
            data = fh.read(MAX_INPUT_BYTES + 1)      # bounded: a file growing meanwhile too
    except OSError as exc:
        raise InputError(f"cannot read {path}: {exc.strerror or exc}") from None
    finally:
        os.close(fd)
    if len(data) > MAX_INPUT_BYTES:
        raise InputError(f"larger than {MAX_INPUT_BYTES:,} bytes (1 MB), the most an input file "
                         "may be")
    try:
        return tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise InputError(f"cannot read {path}: not UTF-8 text ({exc.reason} at byte "
                         f"{exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise InputError(f"not valid TOML: {exc}") from None
    except ValueError:               # int() refused an integer of too many digits
        raise InputError(f"not valid TOML: an integer of more than "
                         f"{sys.get_int_max_str_digits()} digits") from None
    except RecursionError:
        raise InputError("not valid TOML: arrays or tables nested too deeply") from None
