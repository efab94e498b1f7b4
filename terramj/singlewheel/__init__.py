"""The single-wheel test rig: soil-bin trials in the model (:mod:`.trials`), fitting a soil to
them (:mod:`.calibration`) and predicting them with a fixed one (:mod:`.validation`)."""
