"""Interop: file formats, exporters and environments that other tools accept.

The fuzzy file formats (FLL, FIS), the exporters (C, FMU) and the Gymnasium environments
(``import abslab.interop.gym`` registers them).
"""
