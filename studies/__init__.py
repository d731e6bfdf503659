"""Studies: the closed-loop engine, study set-up, and the applications built on them."""
