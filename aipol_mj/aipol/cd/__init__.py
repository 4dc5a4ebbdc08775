"""Counter-demonstrations: generation (the `generators` registry), ranking (Eq. 3), the
damped copy of the physics and the informative part (`dissipation`); options in `options`."""
