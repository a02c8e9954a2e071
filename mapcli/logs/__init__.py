"""Reading logs (being split into modules)."""

from __future__ import annotations

from mapcli.logs.container import (
    ChannelSummary,
    LogStreams,
    LogSummary,
    Stream,
    inspect_log,
    read_log,
    resolve_log_path,
    select_topics,
    why_unrecoverable,
)

__all__ = ["ChannelSummary", "LogStreams", "LogSummary", "Stream", "inspect_log", "read_log",
           "resolve_log_path", "select_topics", "why_unrecoverable"]
