"""Vocabulary every layer shares: imports nothing of effmass (see docs/ARCHITECTURE.md)."""
