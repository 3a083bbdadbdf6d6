# A cube of side 2: the four bottom vertices lead, the four top vertices
# follow, 17 follower edges (the top square and its two diagonals, the four
# verticals, seven of the eight side-face diagonals) and the constant
# disturbance bound psitilde = 0.4. psi = 0.2 (sin(x1 + t), cos(x2), sin(x3)):
# ||psi|| <= 0.2 sqrt(3) = 0.346 < 0.4 everywhere. The compensation-free ball
# cannot absorb a disturbance that does not decay at a = 2; the sliding-pattern
# certificate (2^17 sliding sets) proves the start: a b = 20 > kappa_P.
name: cube-3d
description: 3-D cube, four leaders below, four followers above, a constant disturbance bound; certified by the sliding-pattern certificate.
notes: >-
  Hand-made 3-D example (not from the paper) where only the sliding-pattern
  certificate proves the start; its search examines all 2^17 - 1 sliding sets.
dimension: 3
robots:
  - {id: 1, role: leader,   target: [0, 0, 0]}
  - {id: 2, role: leader,   target: [2, 0, 0]}
  - {id: 3, role: leader,   target: [2, 2, 0]}
  - {id: 4, role: leader,   target: [0, 2, 0]}
  - {id: 5, role: follower, target: [0, 0, 2], initial: [0.3, -0.2, 2.1]}
  - {id: 6, role: follower, target: [2, 0, 2], initial: [2.2, 0.3, 1.8]}
  - {id: 7, role: follower, target: [2, 2, 2], initial: [1.7, 2.1, 2.2]}
  - {id: 8, role: follower, target: [0, 2, 2], initial: [-0.2, 1.8, 2.1]}
edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 1]
  - [5, 6]
  - [6, 7]
  - [7, 8]
  - [8, 5]
  - [5, 7]
  - [6, 8]
  - [1, 5]
  - [2, 6]
  - [3, 7]
  - [4, 8]
  - [1, 6]
  - [2, 5]
  - [2, 7]
  - [3, 6]
  - [3, 8]
  - [4, 7]
  - [4, 5]
dynamics:
  default: ["0.2*sin(x1 + t)", "0.2*cos(x2)", "0.2*sin(x3)"]
bound: "0.4"
gains: {a: 2, b: 10}
sigma: auto
simulation: {horizon: 10, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
