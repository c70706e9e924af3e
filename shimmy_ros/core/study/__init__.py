"""Design studies: many evaluations of the gear model over parameter grids or distributions.

A study is a YAML specification (:mod:`.spec`, read by the bounded, strict
:mod:`.spec_file`): a base gear, the varied parameters as a grid or as distributions, the
quantities to compute per sample. It runs in chunks of samples, in this process, on an
authenticated local Dask cluster, an existing scheduler, a batch system or as a job array
(:mod:`.execution`, :mod:`.clusters`), and writes one Parquet row per sample, a summary JSON
and figures (:mod:`.results`, :mod:`.figures`). Every sample's values and random streams
depend only on the study seed and the sample's index (:mod:`.sampling`), so a result does
not depend on where, in which order or in how many pieces it was computed. The quantities
are a registry (:mod:`.quantities`): a new one is a class with its columns and a
``compute`` method.

Nothing here imports rclpy; Dask and pyarrow are imported when a study runs.
"""
