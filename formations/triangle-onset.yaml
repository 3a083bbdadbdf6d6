# The one-follower triangle of triangle-far started at (3.5, 2.5): ||e(0)|| = 2.69 against
# r_sigma = sqrt(13)/2 = 1.8028, and the follower's bearing to leader 1 reaches its target at
# t = 0.0899 (a sliding onset) before the trajectory is inside the pattern-certified ball
# (t = 0.2145). The validated transient passes the onset with its sliding-aware step
# (docs/theory.md section 16.5): the sliding edge carried by its normal coordinate and a
# scalar nonlinear comparison, the rest in reduced coordinates; then the sliding-pattern
# certificate (section 15) from T on.
name: triangle-onset
description: The constant-disturbance triangle from a far start that slides before it reaches the ball; certified by the sliding-aware validated transient.
notes: >-
  Hand-made example (not from the paper): the start lies outside r_sigma and slides before
  it reaches the ball, so only a hybrid certificate whose enclosure passes a sliding onset
  can prove it.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [0, 0]}
  - {id: 2, role: leader,   target: [2, 0]}
  - {id: 3, role: follower, target: [1, 1.5], initial: [3.5, 2.5]}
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
