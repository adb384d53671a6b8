"""``epid demo``: the whole chain on the shipped logs."""
