"""The one exception type soarobot raises for bad input, and its one warning type (the checks that raise it
are in :mod:`soarobot.foundation.checks`)."""

from __future__ import annotations


class SoarobotError(ValueError):
    """Bad input to soarobot: a model, an array, a file or a setting that cannot be used.

    It subclasses ValueError so that callers who only know the standard library can still catch it.
    The message names the offending link, joint, field or value.
    """


class SoarobotWarning(UserWarning):
    """Something the user should know before trusting a result that was still computed: a control loop that
    is unstable at its sampling period, saturated torques. The command line prints each as one line on
    stderr; runs also record them in their configuration and manifest."""


def one_line(e) -> str:
    """An exception's or a warning's message on one line (white space folded), or its type's name if it has
    none: the form every message soarobot prints or raises about someone else's error takes."""
    return " ".join(str(e).split()) or type(e).__name__
