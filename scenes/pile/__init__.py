"""The poured pile's parts, for the pile scenes beside them to assemble: its set-up (``setup``: base,
contact law, domain, model), its insertion (``insertion``: sites and activation of a batch) and its
measurement report (``report``: VTK point data, surface profile, the printed line)."""
