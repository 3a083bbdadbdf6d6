# The one-follower triangle of triangle-constant started far outside every ball certificate:
# ||e(0)|| = 2.5 against r_sigma = sqrt(13)/2 = 1.8028 (at ||e|| = r_sigma an admissible error
# puts the follower on a leader's line: no ball in ||e|| can reach this start). It is certified
# by the validated transient (docs/theory.md section 16): an enclosure of [0, T] in ball
# arithmetic until the trajectory is inside the pattern-certified ball, then the sliding-pattern
# certificate (section 15) from T on. The follower reaches the ball before its first sliding
# onset (t = 0.19), which the enclosure does not pass yet (see docs/theory.md 16.4).
name: triangle-far
description: The constant-disturbance triangle from a far start; certified by the validated transient.
notes: >-
  Hand-made example (not from the paper): the start lies outside r_sigma, so only a
  hybrid certificate (enclosure of the transient, then the ball) can prove it.
dimension: 2
robots:
  - {id: 1, role: leader,   target: [0, 0]}
  - {id: 2, role: leader,   target: [2, 0]}
  - {id: 3, role: follower, target: [1, 1.5], initial: [1, 4]}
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
