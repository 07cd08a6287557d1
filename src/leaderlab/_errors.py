"""The one exception type that leaderlab raises for bad input."""

__all__ = ["LeaderlabError"]


class LeaderlabError(ValueError):
    """Bad input to leaderlab: the message names the offending value.

    Subclasses :class:`ValueError`, so ``except ValueError`` also catches it.
    The command line turns it into one line on stderr and exit status 2.
    """
