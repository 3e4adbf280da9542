"""The vaeloco services: each a pure core plus a thin Zenoh adapter."""
