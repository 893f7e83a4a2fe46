"""The errors tvfill_rs raises: one family, all of them ``ValueError``.

``except ValueError`` catches every one; the subclasses tell what was wrong:

* :class:`InvalidInputError`: the points, normals or tensors given cannot be used (empty,
  wrong shape, NaN or infinite with its row, too few points, lengths that do not match).
* :class:`InvalidParameterError`: a parameter is out of its range (``k``, ``sigma``,
  ``weights``, ``threshold``, ``workers``, ...) or would make the work take hours.
* :class:`FileFormatError`: a file cannot be read or written (unknown suffix, malformed or
  truncated content, missing columns).

The classes are defined by the Rust extension, so that its errors and the Python layer's are
the same classes.
"""

from ._core import FileFormatError, InvalidInputError, InvalidParameterError, TvfillError

__all__ = ["FileFormatError", "InvalidInputError", "InvalidParameterError", "TvfillError"]


def first_line(error: Exception) -> str:
    """The first line of an error's message (another library's, in one of ours), or its type."""
    text = str(error).strip()
    return text.splitlines()[0] if text else type(error).__name__
