"""Figures (matplotlib), one module per capability; used by the CLI and the reports."""
