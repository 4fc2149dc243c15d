"""reglab's exception classes (raised by the C++ half, _reglab)."""


class InputError(ValueError):
    """Bad input: a file, a YAML value, a parameter, an argument.

    The text is the CLI's message (``reglab: error: ...`` without the prefix):
    where, what is wrong, and the fix. The parts are attributes:

    message: what is wrong
    fix: how to fix it (None when there is no advice)
    file: the file (or argument) it is about, '<dict>' for a pipeline dict, or None
    line, column: 1-based position in the YAML file, or None
    key: for a pipeline dict, the entry ('refiner.icp_point_to_plane.max_iterations'), or None
    """

    def __init__(self, text, message=None, fix=None, file=None, line=None, column=None, key=None):
        super().__init__(text)
        self.message = text if message is None else message
        self.fix = fix
        self.file = file
        self.line = line
        self.column = column
        self.key = key


class ReglabError(RuntimeError):
    """Work that could not run on valid input (a library failure, every cell of a
    study failed): the CLI's exit code 1. A registration that ran but did not
    converge is not an error: its result says converged=False and why."""
