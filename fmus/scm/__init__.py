"""Soil Contact Model (SCM) on a 2.5D height grid: the C core (scm.h, scm.c) and its ctypes binding."""
