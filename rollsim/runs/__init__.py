"""Runs: the scene registry, and a scene run (or resumed) into a run directory with checkpoints and
provenance.  Below both the studies (a sweep's point is a run) and the command line (``rollsim run``),
so neither reaches into the other to run a scene."""
