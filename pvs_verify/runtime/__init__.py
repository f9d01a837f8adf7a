"""Tools without paper knowledge: atomic writes, the cache, progress, output folders, journals,
worker processes, input files."""
