"""The scripts' command-line edge: a user error is ONE line on stderr and exit status 2.

``ArgumentParser`` replaces argparse's usage-plus-error text by one line naming the argument;
:func:`run` calls a script's ``main`` and turns the user errors it lets through (a missing or
unreadable file, a bad scenario value: OSError, ValueError, yaml's errors) into one line naming
the file or key, never a traceback. Exit codes: 2 user error, 130 Ctrl-C; anything else is the
script's own.
"""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Callable
from typing import Any, NoReturn

EXIT_USER_ERROR = 2


def one_line(exc: BaseException) -> str:
    """``str(exc)`` on one line (yaml and argparse messages span several)."""
    text = " ".join(str(exc).split()) or type(exc).__name__
    if isinstance(exc, OSError) and exc.filename is not None and str(exc.filename) not in text:
        text = f"{exc.filename}: {text}"
    return text


class ArgumentParser(argparse.ArgumentParser):
    """argparse with a one-line error (``prog: error: message``), exit status 2."""

    def error(self, message: str) -> NoReturn:
        self.exit(EXIT_USER_ERROR, f"{self.prog}: error: {' '.join(message.split())}\n")


def user_errors() -> tuple[type[BaseException], ...]:
    errors: list[type[BaseException]] = [OSError, ValueError, KeyError, TypeError]
    try:
        import yaml

        errors.append(yaml.YAMLError)
    except ImportError:  # pragma: no cover
        pass
    return tuple(errors)


def run(main: Callable[..., Any], prog: str | None = None) -> int:
    """``main()``'s exit code, or 2 with one stderr line on a user error, 130 on Ctrl-C.

    Set ``ROV_TRACEBACK=1`` in the environment to see the traceback of such an error.
    """
    prog = prog or os.path.basename(sys.argv[0])
    try:
        code = main()
    except KeyboardInterrupt:
        return 130
    except user_errors() as exc:
        if os.environ.get("ROV_TRACEBACK") == "1":
            raise
        print(f"{prog}: error: {one_line(exc)}", file=sys.stderr)
        return EXIT_USER_ERROR
    return 0 if code is None else int(code)
