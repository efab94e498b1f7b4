"""The bottom layer: seeds (:mod:`.seeds`), output folders (:mod:`.outdir`) and the
"unknown X; valid Xs" message (:mod:`.names`). Imports nothing else of terramj."""
