# Paper Section 4.1 (Case 1): two regular pentagons of side 3 sharing the
# leader edge (3,0)-(6,0), fixed leaders, psi_i per (24), gains a = 10, b = 2.
#
# RECONSTRUCTED: the paper's Fig. 1(a) (the sensing topology) is missing from
# the text we have. The targets follow the caption ("two pentagons together"),
# the leader positions (3,0), (6,0) and the follower labels 3..8; the 15 edges
# (9 pentagon sides, 6 diagonals) are our choice, listed in `notes` below;
# the maths bearingcert certifies is in docs/theory.md.
# The follower initial positions are the paper's six points, in order.
name: paper-case1
description: Two pentagons, fixed leaders (paper Section 4.1); topology reconstructed.
notes: >-
  Sensing graph reconstructed (paper Fig. 1(a) lost): upper pentagon 1-2-3-4-5,
  lower pentagon 1-2-6-7-8 (mirror image), diagonals 1-3 2-4 1-4 2-7 1-6 2-8.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [3, 0]}
  - {id: 2, role: leader,   target: [6, 0]}
  - {id: 3, role: follower, target: ["6 + 3*cos(2*pi/5)", "3*sin(2*pi/5)"], initial: [15.9, 2]}
  - {id: 4, role: follower, target: ["9/2", "3*sin(2*pi/5) + 3*sin(pi/5)"], initial: [10, 2]}
  - {id: 5, role: follower, target: ["3 - 3*cos(2*pi/5)", "3*sin(2*pi/5)"], initial: [-5, 1]}
  - {id: 6, role: follower, target: ["6 + 3*cos(2*pi/5)", "-3*sin(2*pi/5)"], initial: [-5.9, 3]}
  - {id: 7, role: follower, target: ["9/2", "-3*sin(2*pi/5) - 3*sin(pi/5)"], initial: [4, -9]}
  - {id: 8, role: follower, target: ["3 - 3*cos(2*pi/5)", "-3*sin(2*pi/5)"], initial: [14, -8]}
edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 5]
  - [5, 1]
  - [2, 6]
  - [6, 7]
  - [7, 8]
  - [8, 1]
  - [1, 3]
  - [2, 4]
  - [1, 4]
  - [2, 7]
  - [1, 6]
  - [2, 8]
dynamics:
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)"]
bound: "1/(t+1)"
leaders:
  velocity: null
gains: {a: 10, b: 2}
gain_limits: {a: [1, 50], b: [0.5, 4]}
sigma: auto
simulation: {horizon: 30, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
