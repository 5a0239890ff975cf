"""NumPy / SciPy reference implementations of every device kernel (parity tests and benchmarks)."""
