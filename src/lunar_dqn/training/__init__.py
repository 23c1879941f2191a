"""One population's training: the builder, the loop, its state, scoring, compiling and progress."""
