# NEAR-DEGENERATE: unique, but only just. Follower 3 sits 1/50 above the
# midpoint of the leader edge 1-2 and sees only the two leaders, so the two
# bearings that fix it are nearly parallel (they differ by about 0.02 rad): its
# position along the leader edge is barely constrained. Follower 4 sits above
# and sees both leaders. lambda_min(B_ff) = 2/10001 ~ 2e-4 (the x-motion of
# follower 3) — small but positive, and the exact rigorous bound proves it.
# A controller certified by Theorem 1 needs a b larger in proportion to
# 1/lambda_min, so this spec is a stress test for the gain conditions and for
# the integrator.
name: near-degenerate
description: Nearly collinear follower between the two leaders; lambda_min(B_ff) = 2/10001.
notes: Hand-made test formation (not from the paper).
dimension: 2
robots:
  - {id: 1, role: leader,   target: [0, 0]}
  - {id: 2, role: leader,   target: [4, 0]}
  - {id: 3, role: follower, target: [2, "1/50"], initial: [2.5, 0.6]}
  - {id: 4, role: follower, target: [2, 2],      initial: [1.2, 2.9]}
edges:
  - [1, 2]
  - [1, 3]
  - [2, 3]
  - [1, 4]
  - [2, 4]
dynamics:
  default: ["0.5*sin(i*x1)/(t+1)", "0.5*sin(i*x2)/(t+1)"]
bound: "1/(t+1)"
leaders:
  velocity: null
gains: {a: 10, b: 2}
gain_limits: {a: [1, 200], b: [0.5, 10]}
sigma: auto
simulation: {horizon: 30, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
