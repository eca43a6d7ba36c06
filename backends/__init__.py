"""Simulation backends that run the packing protocols and write LAMMPS-format dumps.

Data flows one way: backends → dump files → :mod:`jamanalysis`.
"""
