"""Error types. The CLI prints ``str(error)`` as one line and exits with
``error.exit_code``: 2 for bad input the user can fix, 1 for failures."""


class ExertionError(Exception):
    """A failure the tool reports as one clear line (exit code 1)."""

    exit_code = 1


class InputError(ExertionError):
    """Bad input: a file or a value the user gave is wrong (exit code 2)."""

    exit_code = 2


class SessionError(InputError):
    """A session folder or one of its files is malformed.

    ``problems`` holds every problem found, each already formatted as
    ``file: field: message``; ``str()`` joins them one per line.
    """

    def __init__(self, problems):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


class LockedError(ExertionError):
    """Another running instance holds the annotator file's lock."""
