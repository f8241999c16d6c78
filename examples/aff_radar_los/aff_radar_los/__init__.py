"""A radar-like LOS sensor model: an example plug-in of the AFF SITL (docs/plugins.md)."""
