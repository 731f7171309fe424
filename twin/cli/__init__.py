"""The twin command line: one module per verb family, shared argument groups in args."""
