"""wrinkletk_cli: the command-line front end (parses, calls the library, reports)."""
