# A unit square with both diagonals (the complete graph K4), leaders 1 and 2
# adjacent. Closed form: lambda_min(B_ff) = 1 - 1/sqrt(2) ~ 0.2929. The gains
# a = 20, b = 2 (a*b = 40) lie well above condition (8)'s threshold kappa1
# (about 17 with the a-priori sigma), so Theorem 1 applies: this is the
# shipped example of a formation bearingcert certifies.
# psi_i like the paper's (24), scaled by 0.1, with psitilde = 0.1/(t+1).
name: square
description: Unit square with both diagonals, fixed leaders; gains satisfy Theorem 1.
notes: >-
  Hand-made example (not from the paper); the closed form of lambda_min makes
  it a reference for the rigidity and gain computations.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [0, 0]}
  - {id: 2, role: leader,   target: [1, 0]}
  - {id: 3, role: follower, target: [1, 1], initial: [1.3, 1.4]}
  - {id: 4, role: follower, target: [0, 1], initial: [-0.2, 1.3]}
edges:
  - [1, 2]
  - [2, 3]
  - [3, 4]
  - [4, 1]
  - [1, 3]
  - [2, 4]
dynamics:
  default: ["0.05*sin(i*x1)/(t+1)", "0.05*sin(i*x2)/(t+1)"]
bound: "0.1/(t+1)"
gains: {a: 20, b: 2}
gain_limits: {a: [1, 50], b: [0.5, 4]}
sigma: auto
simulation: {horizon: 10, rtol: 1.0e-6, atol: 1.0e-8, regularization: 1.0e-6}
