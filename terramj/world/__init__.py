"""The world the rover drives in: obstacles, soft-soil regions and layouts (:mod:`.obstacles`)
and the external push (:mod:`.disturbance`)."""
