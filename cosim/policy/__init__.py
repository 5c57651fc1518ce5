"""The seam between the master and decision makers: the protocol, the registry, the random policy."""
