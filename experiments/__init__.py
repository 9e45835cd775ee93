"""Validation, tables, the range study, the report and the ``polarwater`` CLI."""
