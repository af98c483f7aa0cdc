"""An entry point run in this process, as ``python -m MODULE ARGS`` runs it: exit code, stdout and stderr.

``runpy.run_module`` runs the module as ``__main__``, with ``sys.argv`` what ``python -m`` gives it, so
the same ``entry_point()`` runs (``ephem_core.cli.run_main``: an ephem error is one ``PROG: ...`` line and
exit 2) and the program name that starts its lines is the same. The modules it imports are imported once
per test process, which is what makes it fast. What it does not check is the interpreter around it
(imports at start-up, the exit status as the OS reports it): a test that needs those starts a process.
"""

from __future__ import annotations

import contextlib
import io
import runpy
import sys
import traceback
import warnings
from dataclasses import dataclass


@dataclass
class Finished:
    returncode: int
    stdout: str
    stderr: str


def run_entry_point(module: str, args: list) -> Finished:
    """Run ``python -m module *args`` here: its exit code, and what it printed meanwhile."""
    out, err, crash = io.StringIO(), io.StringIO(), ""
    saved = sys.argv
    sys.argv = [module, *map(str, args)]  # runpy puts the module's file first, as python -m does
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
            # The module is imported already (by the test, or a run before): runpy says so, and runs it anew.
            warnings.filterwarnings("ignore", "'.*' found in sys.modules", RuntimeWarning)
            runpy.run_module(module, run_name="__main__", alter_sys=True)
    except SystemExit as done:
        code = done.code
    except Exception:  # what the interpreter would print before exiting 1
        code, crash = 1, traceback.format_exc()
    else:
        code = 0
    finally:
        sys.argv = saved
    if isinstance(code, str):  # sys.exit("text"): the text on stderr, exit 1
        code, crash = 1, code + "\n"
    return Finished(0 if code is None else code, out.getvalue(), err.getvalue() + crash)


def run_module_command(args: list) -> Finished:
    """``[python, "-m", MODULE, *ARGS]`` (the tests' ``module(...)`` lists) run in this process."""
    if len(args) < 3 or args[0] != sys.executable or args[1] != "-m":
        raise ValueError(f"not a python -m command: {args[:3]}")
    return run_entry_point(str(args[2]), list(args[3:]))
