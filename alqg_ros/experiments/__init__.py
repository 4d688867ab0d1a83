"""Scenario files, offline outputs, figures and tables."""
