"""Scene set-ups of rollsim (installed as ``rollsim.scenes``): ``rollsim list`` lists every module here
that declares NAME, PARAMS, CASES and run(); ``rollsim run NAME`` runs one."""
