"""Exceptions shared by the library and mapped to exit codes by the command line.

- :class:`InputError` (exit code 2): bad input from the user (a scene key, a file, an
  option); the message names the key, the value and what is allowed.
- :class:`SolverError` (exit code 1): a computation that did not converge or broke down.
"""


class InputError(ValueError):
    """Bad user input; the message is one line naming the key, the value and what is allowed."""


class SolverError(RuntimeError):
    """A solver failed (no convergence, breakdown); the message says where and why.

    The work done before the failure, set by the iteration that raised or passed it on (FE
    Newton, :func:`wrinkletk.fe.newton.newton`): ``iterations`` (nonlinear iterations; -1 if
    unknown), ``krylov_iterations`` (linear iterations, 0 if none or unknown) and
    ``krylov_negative`` (a linear solve met a direction of negative curvature)."""

    def __init__(self, *args, iterations: int = -1, krylov_iterations: int = 0, krylov_negative: bool = False):
        super().__init__(*args)
        self.iterations = iterations
        self.krylov_iterations = krylov_iterations
        self.krylov_negative = krylov_negative
