"""Scenarios as data: the frozen dataclasses, their TOML files (the built-in ones live in
this folder), random obstacle layouts, and the pymunk scene that checks their geometry."""
