"""Reports: the paper's comparisons (:mod:`.reproduce`), the simulation and sampled-data pages
of docs/ and the helpers that write Markdown into them.  The top of the stack below the
commands: nothing imports a report."""
