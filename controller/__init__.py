"""Chassis controllers."""
