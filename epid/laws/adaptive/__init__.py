"""The adaptive law: its parameters and reference controller (law), its prior (the jumps
simulated at export), its C values and templates, and what its checks drive (checks)."""
