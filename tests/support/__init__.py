"""Shared builders of the tests; no test module imports another."""
