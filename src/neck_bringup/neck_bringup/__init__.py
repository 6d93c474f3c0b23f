"""Graph runner, bag tools, recorder, validator and experiment runner of the neck graph."""
