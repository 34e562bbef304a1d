"""Valve identification."""
