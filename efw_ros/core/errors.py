"""The one error type for bad input: a ValueError that names the offending field."""
import math
from pathlib import Path

import numpy as np
import yaml


class InputError(ValueError):
    """Bad input. ``field`` names what was wrong (a YAML key path, a parameter, an argument)."""

    def __init__(self, field: str, message: str):
        self.field = field
        super().__init__(f"{field}: {message}")


def require_finite(field: str, value, *, positive: bool = False, nonnegative: bool = False) -> float:
    """Return ``value`` as a float, or raise InputError naming ``field``."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(field, f"expected a number, got {value!r}") from None
    if not math.isfinite(v):
        raise InputError(field, f"must be finite, got {v}")
    if positive and not v > 0:
        raise InputError(field, f"must be > 0, got {v}")
    if nonnegative and not v >= 0:
        raise InputError(field, f"must be >= 0, got {v}")
    return v


def require_ns(field: str, value) -> int:
    """``value`` as an integer time in nanoseconds (a Python or numpy integer, not a bool), or
    raise InputError naming ``field``."""
    import numpy as np
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(field, f"expected an integer time in nanoseconds, got {value!r}")
    return int(value)


NS_PER_S = 1_000_000_000


def seconds_to_ns(field: str, t: float) -> int:
    """Integer nanoseconds of ``t`` seconds (rounded to the nearest ns)."""
    return int(round(require_finite(field, t) * NS_PER_S))


def require_array(field: str, value, n=None, *, vector: bool = True, broadcast: bool = False,
                  positive: bool = False, nonnegative: bool = False):
    """``value`` as a float ndarray, or raise InputError naming ``field``.

    ``vector``: must be 1-D (of length ``n`` if given; with ``broadcast`` a scalar becomes ``n``
    copies). Otherwise any shape. All entries finite, and > 0 / >= 0 if asked."""
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(field, f"expected numbers, got {value!r}") from None
    if vector:
        if a.ndim == 0 and broadcast and n is not None:
            a = np.full(n, float(a))
        if a.ndim != 1:
            raise InputError(field, f"expected a 1-D array, got shape {a.shape}")
        if n is not None and a.shape[0] != n:
            raise InputError(field, f"expected {n} values (one per mode), got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise InputError(field, "must be finite")
    if positive and not np.all(a > 0):
        raise InputError(field, "must be > 0")
    if nonnegative and not np.all(a >= 0):
        raise InputError(field, "must be >= 0")
    return a


def load_yaml(path, field: str):
    """Parse the YAML file ``path``; a missing file or malformed YAML raises InputError naming
    ``field``."""
    p = Path(path)
    if not p.is_file():
        raise InputError(field, f"no such file: {p}")
    try:
        return yaml.safe_load(p.read_text())
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise InputError(field, f"malformed YAML in {p}: {exc}".replace("\n", " ")) from None
