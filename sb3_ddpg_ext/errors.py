"""
The package's error classes, at the bottom of its import graph: this module imports nothing from the package, so
that every other module can raise them.
"""

import os

__all__ = ["HyperparamsError"]


class HyperparamsError(ValueError):
    """
    A hyperparameter file, entry or value that cannot be used; the message names the file, the entry and the key.

    :param message: what is wrong
    :param file: the file (or another source, such as ``"preset 'td3'"`` or ``"command line"``)
    :param entry: the entry of the file (an env id or ``default``)
    :param key: the key within the entry
    """

    def __init__(
        self,
        message: str,
        file: "str | os.PathLike[str] | None" = None,
        entry: str | None = None,
        key: str | None = None,
    ):
        self.message = message
        self.file = None if file is None else str(file)
        self.entry = entry
        self.key = key
        where = []
        if self.file is not None:
            where.append(self.file)
        if entry is not None:
            where.append(f"entry '{entry}'")
        if key is not None:
            where.append(f"key '{key}'")
        super().__init__(f"{', '.join(where)}: {message}" if where else message)
