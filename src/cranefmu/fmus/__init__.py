"""FMI 2.0 co-simulation bindings: thin wrappers mapping FMU variables onto the models."""
