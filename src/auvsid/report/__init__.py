"""Figures and reports (matplotlib with the Agg backend; nothing here needs a display)."""
