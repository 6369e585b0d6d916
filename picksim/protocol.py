"""The version of the benchmark's rules (docs/PROTOCOL.md); raise it when a rule changes."""

PROTOCOL_VERSION = "2.0"
