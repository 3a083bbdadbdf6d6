# NOT UNIQUE on purpose: a regular hexagon of side 2 with only its six sides as
# edges (a cycle), leaders 1 and 2 adjacent and fixed. A cycle's bearings do not
# fix the followers: B_ff is singular (null space of dimension 3 — every
# follower can move), so `bearingcert rigidity cycle` exits 1, lists the free
# followers and suggests chords that fix it. The framework is not
# infinitesimally bearing rigid either. Targets as paper-case2 (exact sqrt(3)).
name: cycle
description: Hexagon with cycle edges only; not uniquely determined by the leaders.
notes: >-
  Negative example for Lemma 1. Gains and simulation settings as paper-case1
  so that the closed loop can still be simulated (it will not converge to a
  unique formation).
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
dynamics:
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)"]
bound: "1/(t+1)"
leaders:
  velocity: null
gains: {a: 10, b: 2}
sigma: auto
simulation: {horizon: 20, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
