"""`python -m coher_kit ...`: the `coher-kit` command (for scripts that run it with a given interpreter)."""

from coher_kit.cli import main

main()
