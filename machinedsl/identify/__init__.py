"""Identification: fitting error models to measurements, identifiability, diagnosis of what is missing."""
