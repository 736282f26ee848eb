"""Identification: base parameters, excitation, estimation from data, the identified model file."""
