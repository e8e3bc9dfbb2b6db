"""Many seeds (`coher-kit sweep`, local processes or a Ray cluster) and the paper-style report."""
