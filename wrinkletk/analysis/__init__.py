"""wrinkletk.analysis (see DESIGN.md)."""
