"""What a run measured: the per-step records, the output contract's columns and the per-ego
summary metrics. Imports world and planning's plain types (cosim only for type hints).
"""
