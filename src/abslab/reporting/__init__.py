"""Reporting: the paper's figures (matplotlib) and the interactive HTML report (Plotly)."""
