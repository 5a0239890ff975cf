"""Torch door detector: model, synthetic data set from the embedded renderer, training, inference."""
