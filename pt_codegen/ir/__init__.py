"""The statement language every layer above writes and reads: typed struct fields, named
assignments, branches, the :class:`~pt_codegen.ir.statements.StepProgram` of one design and the
passes over it (CSE, pruning, folding).  It knows no paper and no backend."""
