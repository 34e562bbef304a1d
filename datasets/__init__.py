"""Synthetic rigs with a known truth and the experiments a lab runs on a real one."""
