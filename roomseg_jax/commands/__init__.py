"""Sub-commands of the `roomseg` CLI: one module each, with add_arguments(parser) and main(args) -> int."""
