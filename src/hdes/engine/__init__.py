"""Training and evaluation: recipes, the training loop, checkpoints, metrics over datasets."""
