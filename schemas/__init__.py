"""JSON Schemas and the channel alias table (installed as ``labkit.schemas``)."""
