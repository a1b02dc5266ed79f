"""The reference rig driver on a real device transport, for a lab to copy (docs/rig-example.md)."""
