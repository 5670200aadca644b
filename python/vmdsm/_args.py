"""Argument checks shared by the module's functions.

Each raises TypeError for a value of the wrong type and ValueError for a value out of range, and
names the argument, so that a mistake is reported where it was made rather than as a cast error
of the extension (which would still be an exception, never a crash).
"""

import operator
import os


def type_name(value):
    return type(value).__name__


def path(value, name):
    """A str or os.PathLike (str or bytes) as a str path."""
    if isinstance(value, (str, bytes, os.PathLike)):
        p = os.fspath(value)
        p = os.fsdecode(p) if isinstance(p, bytes) else p
        if p == "":
            raise ValueError(f"{name}: an empty path")
        if "\0" in p:
            raise ValueError(f"{name}: the path contains a NUL character")
        return p
    raise TypeError(f"{name}: expected a path (str or os.PathLike), got {type_name(value)}")


def integer(value, name, lo=None, hi=None):
    """An int (or NumPy integer; not a bool, not a float) within [lo, hi]."""
    if isinstance(value, bool) or isinstance(value, float):
        raise TypeError(f"{name}: expected an int, got {type_name(value)}")
    try:
        v = operator.index(value)
    except TypeError:
        raise TypeError(f"{name}: expected an int, got {type_name(value)}") from None
    if lo is not None and v < lo:
        raise ValueError(f"{name}: {v} is less than {lo}")
    if hi is not None and v > hi:
        raise ValueError(f"{name}: {v} is more than {hi}")
    return v


def number(value, name):
    """A real number (int, float or NumPy scalar; not a bool), finite."""
    if isinstance(value, bool) or isinstance(value, (str, bytes)):
        raise TypeError(f"{name}: expected a number, got {type_name(value)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise TypeError(f"{name}: expected a number, got {type_name(value)}") from None
    if v != v or v in (float("inf"), float("-inf")):
        raise ValueError(f"{name}: must be finite, got {v}")
    return v


def optional_number(value, name):
    return None if value is None else number(value, name)


def string(value, name, choices=None):
    if not isinstance(value, str):
        raise TypeError(f"{name}: expected a str, got {type_name(value)}")
    if choices is not None and value not in choices:
        raise ValueError(f"{name}: {value!r} is not one of {', '.join(choices)}")
    return value


def optional_string(value, name, choices=None):
    return None if value is None else string(value, name, choices)


def triple(value, name, kind=integer, **bounds):
    """Three values (a list, tuple or NumPy array), each checked by `kind`."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        raise TypeError(f"{name}: expected three values, got {type_name(value)}")
    items = list(value)
    if len(items) != 3:
        raise ValueError(f"{name}: expected three values, got {len(items)}")
    return [kind(v, f"{name}[{i}]", **bounds) for i, v in enumerate(items)]


def dims(value, name):
    """An int n (a cube n^3) or three positive sizes."""
    if not isinstance(value, bool):
        try:
            n = operator.index(value)
        except TypeError:
            n = None
        if n is not None:
            n = integer(n, name, lo=1)
            return [n, n, n]
    return triple(value, name, integer, lo=1)


def threads(value, name="threads", hi=256):
    """None (the default count) as 0, else 1..hi."""
    return 0 if value is None else integer(value, name, lo=1, hi=hi)
