"""Planning on U through the known model: the protocol, the registry, the greedy and the
sampling planners, the near-goal switch; each planner's options in `options`."""
