"""The vehicle: the rover's parameters (:mod:`.rover`), what its sensors give
(:mod:`.sensing`), the online soil and disturbance estimators (:mod:`.estimation`) and its
traction envelope (:mod:`.mobility`, checked in simulation by :mod:`.envelope_sim`)."""
