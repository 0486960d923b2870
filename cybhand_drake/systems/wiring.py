"""Rewiring a diagram under construction: putting a system on a signal that is already connected."""

from __future__ import annotations

__all__ = ["readers", "rewire"]


def readers(builder, output_port) -> list:
    """The input ports ``output_port`` feeds in ``builder`` (a DiagramBuilder not yet built)."""
    system, index = output_port.get_system(), output_port.get_index()
    return [dst.get_input_port(port) for (dst, port), (src, out) in builder.connection_map().items()
            if src is system and out == index]  # fmt: skip


def rewire(builder, output_port, new_output, inputs) -> None:
    """Feed each of ``inputs`` from ``new_output`` instead of ``output_port``."""
    for port in inputs:
        builder.Disconnect(output_port, port)
        builder.Connect(new_output, port)
