"""The exceptions mdwt raises. Every one derives from :class:`mdwt.Error` and from the
built-in exception a Python user would expect for it, so ``except ValueError`` and
``except FileNotFoundError`` work as they do elsewhere."""


class Error(Exception):
    """Base class of every error mdwt raises."""


class InputError(Error, ValueError):
    """A source, option or transfer function mdwt cannot use (a bad file's contents, an
    unknown method, a negative spacing, …). The message names the file or option."""


class FileError(Error, OSError):
    """A file could not be read or written."""


class NotFoundError(FileError, FileNotFoundError):
    """A file that does not exist."""


class RenderError(Error, ValueError):
    """A scene or setting the renderer refuses (a degenerate camera, a medium too dense
    to track, an image too large, …)."""


class OutOfMemoryError(Error, MemoryError):
    """An allocation larger than the memory available, refused before it was made."""


class InternalError(Error, RuntimeError):
    """A bug in mdwt, caught before it could crash the interpreter. Please report it."""


for _cls in (Error, InputError, FileError, NotFoundError, RenderError, OutOfMemoryError, InternalError):
    _cls.__module__ = "mdwt"
del _cls

__all__ = [
    "Error",
    "InputError",
    "FileError",
    "NotFoundError",
    "RenderError",
    "OutOfMemoryError",
    "InternalError",
]
