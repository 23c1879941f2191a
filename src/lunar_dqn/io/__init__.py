"""What a run writes and reads: the run directory, logs, checkpoints and model files, figures, videos."""
