"""Scene set-ups of rollsim (installed as ``rollsim.scenes``); each module also runs as a script."""
