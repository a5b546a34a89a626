"""Dataset converters and recorders."""
