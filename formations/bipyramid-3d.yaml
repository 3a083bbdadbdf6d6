# A 3-D formation with two leaders: a square bipyramid (octahedron) of side 2.
# Leaders 1 and 2 are two adjacent corners of the base square; the other two
# corners and the two apexes (height 3/2 above and below the base centre) are
# followers. 13 edges: the base square, one base diagonal, and each apex to the
# four base corners. B_ff is nonsingular (unique), the framework is
# infinitesimally bearing rigid; all targets are rational, so the rigorous bound
# is exact. Fixed leaders; psi_i like the paper's (24) in three coordinates.
# Small enough to simulate in a second or two. The gains satisfy condition (8),
# so this is the shipped 3-D example of a certified formation.
name: bipyramid-3d
description: Square bipyramid in 3-D, two fixed leaders, 4 followers.
notes: >-
  Hand-made test formation (not from the paper). Followers start within about
  1.5 of their targets.
dimension: 3
robots:
  - {id: 1, role: leader,   target: [0, 0, 0]}
  - {id: 2, role: leader,   target: [2, 0, 0]}
  - {id: 3, role: follower, target: [2, 2, 0],     initial: [3, 3, 0.5]}
  - {id: 4, role: follower, target: [0, 2, 0],     initial: [-1, 2.5, -0.5]}
  - {id: 5, role: follower, target: [1, 1, "3/2"],  initial: [1.5, 0.2, 2.5]}
  - {id: 6, role: follower, target: [1, 1, "-3/2"], initial: [0.3, 1.8, -2.4]}
edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 1]
  - [1, 3]
  - [5, 1]
  - [5, 2]
  - [5, 3]
  - [5, 4]
  - [6, 1]
  - [6, 2]
  - [6, 3]
  - [6, 4]
dynamics:
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)", "0.5*sin(i*x3)/(t+1)"]
bound: "1/(t+1)"                   # ||psi_i|| <= sqrt(3)/2/(t+1) < 1/(t+1): a margin for the proof
leaders:
  velocity: null
gains: {a: 12, b: 2}               # a*b = 24 > kappa1 ~ 21.1: Theorem 1 applies
gain_limits: {a: [1, 50], b: [0.5, 4]}
sigma: auto
simulation: {horizon: 20, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
