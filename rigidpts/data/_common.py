"""Helpers shared by the example constructors of :mod:`rigidpts.data` (private)."""

from __future__ import annotations

from rigidpts.errors import ParameterError

__all__ = ["check_count"]


def check_count(name: str, value: int, minimum: int) -> int:
    """``value`` as an ``int``, refused unless it is a whole number ``>= minimum``.

    Parameters
    ----------
    name : str
        The argument's name, for the message.
    value : int
        The count given (an integral float such as ``4.0`` is accepted).
    minimum : int
        The smallest allowed count.

    Returns
    -------
    int

    Raises
    ------
    ParameterError
        If ``value`` is not integral or is below ``minimum``.

    Examples
    --------
    >>> from rigidpts.data._common import check_count
    >>> check_count("k", 4.0, 3)
    4
    >>> check_count("k", 2, 3)
    Traceback (most recent call last):
    ...
    rigidpts.errors.ParameterError: k must be an integer >= 3, got 2
    """
    if int(value) != value or int(value) < minimum:
        raise ParameterError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)
