"""abslab: antilock-braking (wheel-slip) control toolkit."""

__version__ = "0.1.0"
