"""Prediction vs measurement: comparison rows, return maps, metrics."""
