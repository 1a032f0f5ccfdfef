"""The one exception type that the command line turns into a one-line error and exit code 2."""


class UserError(Exception):
    """Bad input from the user: a file, field or value that is not what was expected.

    The message is a single line that names the file and the line or field, e.g.
    ``scenarios/paper.toml: connections[3]: unknown variable 'plant.xx'``.
    """
