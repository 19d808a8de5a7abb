"""The command line: its subcommands, the console table and the generated schema references.
Imports study, report, energy and everything below; nothing but ``__main__`` imports it.
"""
