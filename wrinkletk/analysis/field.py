"""The field npz of the analysis: defined, written, read and validated by :mod:`wrinkletk.fieldfile`
(below the models and the analysis); re-exported here for the analysis package's callers."""

from ..fieldfile import (FIELD_NAMES, OPTIONAL_KEYS, REQUIRED_KEYS, Field, Grid, check_grid,  # noqa: F401
                         load_field, read_field, save_field, write_field)
