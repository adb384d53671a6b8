"""``epid simulate``: run one experiment on the simulated drive and write its log."""
