"""What is built on trainings: the train/resume API, the paper's experiments, tuning."""
