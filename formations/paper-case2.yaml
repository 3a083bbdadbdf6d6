# Paper Section 4.2 (Case 2): a regular hexagon of side 2 on the leader edge
# (-1,0)-(1,0); both leaders move with velocity (25); psi_i per (24); a = 15, b = 1.
#
# RECONSTRUCTED: the paper's Fig. 1(b) (the sensing topology) is missing; the
# 11 edges (6 sides and 5 diagonals) are our choice, listed in `notes` below
# (the maths bearingcert certifies is in docs/theory.md).
# The paper does not give the followers' initial positions: (3, 1), (2, 5),
# (-2, 4), (-3, 0.5) are our choice.
name: paper-case2
description: Hexagon, moving leaders (paper Section 4.2); topology and initial positions reconstructed.
notes: >-
  Sensing graph reconstructed (paper Fig. 1(b) lost): sides 1-2 2-3 3-4 4-5 5-6 6-1,
  diagonals 1-3 2-6 3-6 1-4 2-5. Follower initial positions chosen by us.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [-1, 0]}
  - {id: 2, role: leader,   target: [1, 0]}
  - {id: 3, role: follower, target: [2, "sqrt(3)"],    initial: [3, 1]}
  - {id: 4, role: follower, target: [1, "2*sqrt(3)"],  initial: [2, 5]}
  - {id: 5, role: follower, target: [-1, "2*sqrt(3)"], initial: [-2, 4]}
  - {id: 6, role: follower, target: [-2, "sqrt(3)"],   initial: [-3, 0.5]}
edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 5]
  - [5, 6]
  - [6, 1]
  - [1, 3]
  - [2, 6]
  - [3, 6]
  - [1, 4]
  - [2, 5]
dynamics:
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)"]
bound: "1/(t+1)"
leaders:
  velocity: ["0.1", "0.1*sin(pi*t/80) + 0.01*cos(pi*t/50)**5"]
gains: {a: 15, b: 1}
sigma: auto
simulation: {horizon: 60, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
