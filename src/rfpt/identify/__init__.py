"""Identification from a log: one-axis models and robots (docs/logs.md)."""
