"""coher-kit: author, check, preview and train environment curricula (COHER) for robot manipulation."""

__version__ = "0.1.0"
