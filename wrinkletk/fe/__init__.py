"""wrinkletk.fe (see DESIGN.md)."""
