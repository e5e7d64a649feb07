"""Offline analysis: bags to records, metrics, tables, figures and the report.  It reads
bags only; it never starts a run."""
