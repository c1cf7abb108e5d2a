"""Benchmarks: scripts that measure speed and accuracy and print their
figures; run each as ``python -m benchmarks.NAME`` from the repository root."""
