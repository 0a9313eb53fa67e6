"""Grader for the sphere-tracing lab: image input and output, image comparison, scoring."""

__version__ = "0.1.0"
