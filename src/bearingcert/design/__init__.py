"""Design tools: formation generators (grid, Delaunay)."""

from __future__ import annotations

from bearingcert.design.generators import (
    KINDS,
    Layout,
    delaunay_layout,
    generate_graph,
    generate_spec,
    grid_layout,
    layout_to_graph,
    make_layout,
    spec_to_yaml,
)

__all__ = [
    "KINDS",
    "Layout",
    "delaunay_layout",
    "generate_graph",
    "generate_spec",
    "grid_layout",
    "layout_to_graph",
    "make_layout",
    "spec_to_yaml",
]
