"""Errors that mean "the user gave bad input": the CLI prints them as one line, no traceback."""


class UserError(ValueError):
    pass
