"""Baseline agents the paper compares AIPoL with."""
