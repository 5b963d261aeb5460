"""The workstation's `racer` subcommands: one module per subcommand, each with `add_arguments` and
`run`, holding nothing that other modules import."""
