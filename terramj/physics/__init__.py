"""The physics: soil parameters (:mod:`.soil`), the wheel-soil model (:mod:`.terramechanics`),
the ground (:mod:`.terrain`) and the force element that couples them to MuJoCo
(:mod:`.coupling`). Imports neither dm_control nor a renderer."""
