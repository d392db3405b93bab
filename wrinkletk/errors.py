"""Exceptions shared by the library and mapped to exit codes by the command line.

- :class:`InputError` (exit code 2): bad input from the user (a scene key, a file, an
  option); the message names the key, the value and what is allowed.
- :class:`SolverError` (exit code 1): a computation that did not converge or broke down.
"""


class InputError(ValueError):
    """Bad user input; the message is one line naming the key, the value and what is allowed."""


class SolverError(RuntimeError):
    """A solver failed (no convergence, breakdown); the message says where and why."""
