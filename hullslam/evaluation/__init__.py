"""Evaluation: accuracy and robustness metrics of estimates against ground truth."""
