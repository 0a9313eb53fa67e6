"""Benchmarks of the sphere-tracing lab: timing, flops, run time against error, the
numerical stress suite and the lecture demo. See bench/README.md."""
