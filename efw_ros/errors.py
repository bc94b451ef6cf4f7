"""The one error type for bad input: a ValueError that names the offending field."""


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
    if v != v or v in (float("inf"), float("-inf")):
        raise InputError(field, f"must be finite, got {v}")
    if positive and not v > 0:
        raise InputError(field, f"must be > 0, got {v}")
    if nonnegative and not v >= 0:
        raise InputError(field, f"must be >= 0, got {v}")
    return v
