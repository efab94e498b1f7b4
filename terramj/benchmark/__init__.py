"""The benchmark: its conditions (:mod:`.conditions`), one executor for many runs
(:mod:`.executor`), the controller comparison (:mod:`.compare`, its report :mod:`.report`),
equal-effort tuning (:mod:`.tuning`) and the performance rates of ``terramj bench``
(:mod:`.performance`)."""
