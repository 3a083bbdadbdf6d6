"""Design tools: formation generators (grid, Delaunay), sensing-topology design, leader selection."""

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
from bearingcert.design.leaders import LeaderSelection, leader_upper_bounds, select_leaders
from bearingcert.design.topology import (
    TopologyDesign,
    candidate_pairs,
    design_topology,
    edge_contributions,
    exhaustive_topology,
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
    "TopologyDesign",
    "candidate_pairs",
    "design_topology",
    "edge_contributions",
    "exhaustive_topology",
    "LeaderSelection",
    "leader_upper_bounds",
    "select_leaders",
]
