"""The lowest layer: what every other package may use and that uses none of them. Names and
identifiers (:mod:`.names`), parameter specifications and the user-facing error
(:mod:`.spec`), the numeric precision (:mod:`.precision`) and the Jinja templates
(:mod:`.templates`)."""
