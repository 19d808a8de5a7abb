"""The base every layer stands on: atomic files and the cache folder, CSV text as pandas writes
it, validated YAML, the progress protocol and the announced log lines. Imports nothing of
emato_sumo but errors.
"""
