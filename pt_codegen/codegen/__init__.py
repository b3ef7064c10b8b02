"""Code generation: a design through the lowering and every backend into one output folder
(:mod:`.emit`), its ``manifest.json`` (:mod:`.manifest`) and the rule for folders the tool
writes (:mod:`.outdir`)."""
