"""Physics for studies rather than flight: the batch model, scenarios and the plots of docs/img."""
