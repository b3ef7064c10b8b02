"""Running what was generated: the C compiler and cffi (:mod:`.build`), the C harnesses built
around a step (:mod:`.harness`) and one stepping interface over the C and the Python reference
(:mod:`.steppers`)."""
