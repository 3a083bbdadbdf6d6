# One follower held by two leaders against a disturbance that never decays
# (psitilde = 0.5 for all t). Closed forms (docs/theory.md section 15): the
# follower's target edges have length s = sqrt(13)/2 and bearings with
# z1.z2 = 5/13, so lambda_min(B_ff) = 8/13, and the sliding patterns are
# Z = {} (kappa = 1/(8 lambda) = 13/64) and one edge sliding
# (kappa = 1/(4 mu) with mu = 1 - (5/13)^2 = 144/169): kappa_P(0) = 169/576.
# With a = 1 the compensation-free ball cannot absorb the disturbance
# (a lambda r / (2 Y(r)) < 0.5 for every r < r_sigma), so only the
# sliding-pattern certificate proves this start: a b = 10 > kappa_P.
# psi = (0.3 sin(x1 + t), 0.3 cos(x2)): ||psi|| <= 0.3 sqrt(2) = 0.424 < 0.5
# everywhere, so Assumption 1 holds on every ball.
name: triangle-constant
description: Two leaders, one follower, a constant disturbance bound; only the sliding-pattern certificate proves it.
notes: >-
  Hand-made example (not from the paper) where the compensation term of law
  (3) is what makes convergence provable: the disturbance does not decay.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [0, 0]}
  - {id: 2, role: leader,   target: [2, 0]}
  - {id: 3, role: follower, target: [1, 1.5], initial: [1.3, 1.0]}
edges:
  - [1, 2]
  - [1, 3]
  - [2, 3]
dynamics:
  default: ["0.3*sin(x1 + t)", "0.3*cos(x2)"]
bound: "0.5"
gains: {a: 1, b: 10}
sigma: auto
simulation: {horizon: 10, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
