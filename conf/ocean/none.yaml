# No ocean forcing: its drag term is skipped.
field: none
