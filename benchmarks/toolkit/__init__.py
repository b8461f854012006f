"""The shared benchmark toolkit: one timing helper, one scene builder, one results writer."""
