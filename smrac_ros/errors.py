"""Errors of the machine a run is on, as opposed to errors of its input.

A bad scenario is a :class:`ScenarioError` (exit status 2: fix the YAML or the
``-p`` override). A :class:`SetupError` says that something outside the scenario cannot be used: a
package that is not installed, a cache folder that cannot be written, a file of an installed
package that does not load. Its message names what failed, where, and what the user can do; the
tools exit 1 on it (a failed run), the nodes 3 (their failure status).
"""

import functools
import sys


class ScenarioError(ValueError):
    """An invalid scenario: the message names the key and the value (also ``smrac_ros.scenario.ScenarioError``)."""


class SetupError(RuntimeError):
    """The environment, not the scenario, is at fault (one-line message: what, where, what to do)."""


def fail(prog: str, message, code: int = 2) -> int:
    """Print a tool's one-line error on stderr and give the status its ``main`` returns.

    Parameters
    ----------
    prog : str
        The tool's name, which starts the line (``<prog>: <message>``).
    message : object
        What failed (a string or an exception, printed as ``str`` of it).
    code : int
        The exit status: 2 for bad input (the default), 1 for a failed run.

    Returns
    -------
    int
        ``code``.
    """
    print(f"{prog}: {message}", file=sys.stderr)
    return code


def exits_on_setup_error(prog: str):
    """Decorate a tool's ``main(argv)``: a :class:`SetupError` becomes one line on stderr and exit 1.

    Parameters
    ----------
    prog : str
        The tool's name, which starts the line (``run_all: <field> <value>: ...``).
    """
    def wrap(main):
        @functools.wraps(main)
        def guarded(argv=None) -> int:
            try:
                return main(argv)
            except SetupError as exc:
                return fail(prog, exc, 1)
        return guarded
    return wrap
