"""Exports of a run for tools outside tamprl (MCAP for Foxglove and other MCAP readers)."""

from tamprl.export.mcap_export import TOPICS, export_mcap

__all__ = ["TOPICS", "export_mcap"]
