"""objcomp-replay: POMDP manipulation planning under object composition uncertainty, logging-first."""

__version__ = "0.1.0"
