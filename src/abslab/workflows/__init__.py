"""Workflows over the core.

The scenario schema and builders, batches, studies, tuning, comparisons, the paper's
reproduction and its theorem check.
"""
