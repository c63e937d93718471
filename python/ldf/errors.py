"""The library's errors: one class per status code of the C ABI (``LDF_ERR_*`` in
``include/ldf.h``), all subclasses of :class:`LdfError`, each with its ``status``. The
message is the library's own (the one ``ldf_last_error`` gives a C caller).

Where a standard exception fits, the class also derives from it, so ``except
ValueError`` catches a refused argument and ``except OSError`` an unreadable file.
"""


class LdfError(Exception):
    """Any failure reported by libldf. ``status`` is the C ABI's status code."""

    status: int = -1

    @property
    def message(self) -> str:
        return str(self.args[0]) if self.args else ""


class NullError(LdfError):
    status = 1


class InvalidArgumentError(LdfError, ValueError):
    """An argument outside its documented domain (``LDF_ERR_INVALID_ARG``)."""

    status = 2


class InvalidMeshError(LdfError, ValueError):
    """Unusable mesh arrays: non-finite coordinates, an index out of range, nothing
    left after cleaning (``LDF_ERR_INVALID_MESH``)."""

    status = 3


class TooLargeError(LdfError, MemoryError):
    status = 4


class BufferTooSmallError(LdfError):
    status = 5


class LdfIOError(LdfError, OSError):
    """A file could not be opened or read (``LDF_ERR_IO``)."""

    status = 6


class FormatError(LdfError, ValueError):
    """A file was read but is malformed: truncated, corrupted (``LDF_ERR_FORMAT``)."""

    status = 7


class NumericalError(LdfError, ArithmeticError):
    """A numerical method failed (``LDF_ERR_NUMERICAL``)."""

    status = 8


class CancelledError(LdfError):
    """The progress callback returned ``False`` (``LDF_ERR_CANCELLED``). An exception
    raised in the callback, or KeyboardInterrupt, is re-raised as itself instead."""

    status = 9


class PanicError(LdfError):
    """An internal error of libldf (``LDF_ERR_PANIC``): please report it."""

    status = 10


class UnsupportedVersionError(LdfError):
    """A file written by a newer libldf (``LDF_ERR_UNSUPPORTED_VERSION``)."""

    status = 11


__all__ = [
    "LdfError",
    "NullError",
    "InvalidArgumentError",
    "InvalidMeshError",
    "TooLargeError",
    "BufferTooSmallError",
    "LdfIOError",
    "FormatError",
    "NumericalError",
    "CancelledError",
    "PanicError",
    "UnsupportedVersionError",
]
