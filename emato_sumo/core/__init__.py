"""The base every layer stands on: atomic files and the cache folder, the cache of compiled
libraries, CSV text as pandas writes it (its floats formatted natively), validated YAML, the
progress protocol and the announced log lines. Imports nothing of emato_sumo but errors.
"""
