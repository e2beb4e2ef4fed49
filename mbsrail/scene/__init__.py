"""The input layer: the scene schema (:mod:`.schema`), safe YAML reading and the up-front resource
limits. Below the model: it imports nothing of mbsrail but :mod:`mbsrail.core` and the errors."""
