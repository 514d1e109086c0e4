"""Exceptions of bopcrane.

Every error the package raises derives from :class:`BopCraneError`; bad input
is a :class:`ParameterError` (a ``ValueError``), a failed computation an
:class:`IntegrationError` or :class:`StaticsError` (``RuntimeError``).
"""


class BopCraneError(Exception):
    """Base class of every bopcrane error."""


class ParameterError(BopCraneError, ValueError):
    """A parameter or argument is unknown, of the wrong type or out of range."""


class IntegrationError(BopCraneError, RuntimeError):
    """The time integration failed (non-finite input or state, divergence)."""


class StaticsError(BopCraneError, RuntimeError):
    """Newton's method for the static equilibrium did not converge."""
