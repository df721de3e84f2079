"""The ``calibrate`` command: fits a model file to measured features and critical speeds."""
