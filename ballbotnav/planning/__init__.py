"""Planning over a policy graph: the single-goal tree, A*, goal sets, reach, approach moves, repair."""
