"""wrinkletk.reduced (see DESIGN.md)."""
